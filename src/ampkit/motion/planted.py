"""Planted clips by name: ``dog_trot_planted`` is ``dog_trot`` with its planted feet's drift taken out of its root path.

Retargeted clips can skate: their planted feet slide along the travel, so the root moves further than legs that
grip would carry it (``ampkit motion info`` says how far). ``ampkit motion export --plant 0.25`` writes a corrected
copy to a file; a name ending in :data:`SUFFIX` does the same in memory when the clip is first loaded, so an env's
config can name the corrected clip (``quadruped-gaits`` does) without a file to make first. The correction is
:func:`ampkit.eval.stance.planted_root` at the landing fraction :data:`PLANT`, on the clip sampled at its own
frame rate: the arrays are those of ``motion export <clip> --fps <its fps> --plant 0.25``.
"""

from __future__ import annotations

import functools

import numpy as np

from ampkit.errors import MotionDataError
from ampkit.motion.clip import MotionClip, check_clip

SUFFIX = "_planted"
"""What a planted clip's name ends in; the rest is its source clip's name."""
PLANT = 0.25
"""Landing fraction of each foot's height range below which the foot counts as planted."""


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
    from ampkit.motion.commands import export_arrays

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
    a = export_arrays(clip, fps, PLANT)
    n = int(a["root_pos"].shape[0])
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
