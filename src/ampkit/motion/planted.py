"""Planted clips by name: ``dog_trot_planted`` is ``dog_trot`` with its planted feet's drift taken out of its root path.

Retargeted clips can skate: their planted feet slide along the travel, so the root moves further than legs that
grip would carry it (``ampkit motion info`` says how far). ``ampkit motion export --plant 0.25`` writes a corrected
copy to a file; a name ending in :data:`SUFFIX` does the same in memory when the clip is first loaded, so an env's
config can name the corrected clip (``quadruped-gaits`` does) without a file to make first. The correction is
:func:`ampkit.eval.stance.planted_root` at the landing fraction :data:`PLANT`, on the clip sampled at its own
frame rate (:func:`sample_arrays`): the arrays are those of ``motion export <clip> --fps <its fps> --plant 0.25``.
"""

from __future__ import annotations

import functools

import numpy as np
import torch

from ampkit.characters import character_ref
from ampkit.errors import MotionDataError
from ampkit.motion.clip import MotionClip, check_clip

SUFFIX = "_planted"
"""What a planted clip's name ends in; the rest is its source clip's name."""
PLANT = 0.25
"""Landing fraction of each foot's height range below which the foot counts as planted."""


def sample_arrays(clip: MotionClip, n: int, fps: float, plant: float | None = None) -> dict[str, np.ndarray]:
    """``clip`` sampled through the motion library at the ``n`` times ``k / fps``, in the npz layout.

    With ``plant`` (a landing fraction of each foot's height range), the planted feet's drift is taken out of
    the root's path (:func:`ampkit.eval.stance.planted_root`; the feet are the character's foot bodies that are
    key bodies): every body's horizontal position gets the offsets and the root's velocity their rate.

    Returns:
        The keys of :mod:`ampkit.motion.formats.npz`: ``root_pos [n, 3]``, ``body_pos [n, nbody, 3]``, ... and
        ``fps``, ``character``, ``loop``, ``body_names``, ``joint_names``.
    """
    from ampkit.eval.stance import planted_root
    from ampkit.motion.library import MotionLibrary
    from ampkit.retarget.pipeline import feet_of

    lib = MotionLibrary([clip], dtype=torch.float64)
    times = torch.arange(n, dtype=torch.float64) / fps
    s = lib.sample(torch.zeros(n, dtype=torch.long), times)
    skel = lib.skeleton
    arrays: dict[str, np.ndarray] = {k: v.numpy() for k, v in s.as_dict().items()}
    if plant is not None:
        feet = [skel.body_index(b) for b in feet_of(clip.character)]
        off = planted_root(arrays["body_pos"][:, feet], 1.0 / fps, plant)
        arrays["root_pos"][:, :2] += off
        arrays["body_pos"][:, :, :2] += off[:, None]
        arrays["root_lin_vel"][:, :2] += np.gradient(off, 1.0 / fps, axis=0)
    arrays.update(
        fps=np.asarray(fps, dtype=np.float64),
        character=np.asarray(character_ref(clip.character.name)),  # a robot from a TOML file: its path
        loop=np.asarray(clip.loop),
        body_names=np.array(skel.body_names),
        joint_names=np.array(skel.dof_joint_names),
    )
    return arrays


def is_planted_name(name: str) -> bool:
    """Whether ``name`` names a planted clip (``dog_pace_planted``), not a file."""
    return name.endswith(SUFFIX) and len(name) > len(SUFFIX) and "/" not in name and "." not in name


@functools.lru_cache(maxsize=32)
def planted_clip(name: str) -> MotionClip:
    """The planted clip ``<source>_planted``, corrected once per process.

    Raises:
        MotionDataError: the source clip is missing or its frames are not evenly spaced.
    """
    from ampkit.motion.clip import load_clip

    source = name[: -len(SUFFIX)]
    try:
        clip = load_clip(source)
    except MotionDataError as e:
        raise MotionDataError(f"{name}: the clip to plant, {e}") from e
    dt = clip.frame_dt
    if not np.allclose(dt, dt[0], rtol=1e-6, atol=0.0):
        raise MotionDataError(
            f"{name}: {source}'s frames are {dt.min():.6g}-{dt.max():.6g} s apart; planting by name needs evenly "
            f"spaced frames (resample it: `ampkit motion export {source} --fps 30 --plant {PLANT} -o planted.npz`)"
        )
    fps = 1.0 / float(dt[0])
    n = clip.num_frames
    a = sample_arrays(clip, n, fps, PLANT)
    return check_clip(
        MotionClip(
            name=name,
            source=f"{clip.source} (planted feet's drift taken out at {PLANT})",
            character=clip.character,
            loop=clip.loop,
            frame_dt=np.full(n - 1, 1.0 / fps),
            root_pos=a["root_pos"],
            root_rot=a["root_rot"],
            dof_pos=a["dof_pos"],
            root_lin_vel=a["root_lin_vel"],
            root_ang_vel=a["root_ang_vel"],
            dof_vel=a["dof_vel"],
        )
    )
