"""ampkit's own interchange format: one ``.npz`` per clip, sampled at a fixed frame rate.

Keys: ``fps``, ``character``, ``loop``, ``body_names``, ``body_pos [T, nbody, 3]``,
``body_rot [T, nbody, 4]``, ``root_pos [T, 3]``, ``root_rot [T, 4]``, ``root_lin_vel [T, 3]``,
``root_ang_vel [T, 3]``, ``joint_names``, ``dof_pos [T, ndof]``, ``dof_vel [T, ndof]``.
World frame, z-up, metres, (w, x, y, z). ``body_*`` are derived (FK) and kept for other tools.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from ampkit.characters import CharacterSpec, get_character
from ampkit.errors import MotionDataError
from ampkit.motion.clip import MotionClip

_REQUIRED = ("fps", "root_pos", "root_rot", "dof_pos", "joint_names")


def save_npz(path: str | Path, **arrays: np.ndarray | float | str | list[str]) -> Path:
    """Write ``arrays`` atomically (temp file + rename), so a crash never leaves half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **{k: np.asarray(v) for k, v in arrays.items()})  # type: ignore[arg-type]
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_npz(path: str | Path, character: CharacterSpec | None = None) -> MotionClip:
    """Read an ampkit ``.npz`` clip.

    Raises:
        MotionDataError: missing file, a missing or mis-shaped field, NaN/inf, or joint names
            that do not match the character.
    """
    path = Path(path)
    if not path.is_file():
        raise MotionDataError(f"{path}: clip file not found")
    try:
        z = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise MotionDataError(f"{path}: not a readable .npz file ({e})") from e
    with z:
        missing = [k for k in _REQUIRED if k not in z.files]
        if missing:
            raise MotionDataError(f"{path}: missing field(s) {missing}; an ampkit clip needs {list(_REQUIRED)}")
        if character is None:
            name = str(z["character"]) if "character" in z.files else "humanoid"
            character = get_character(name)
        skel = character.skeleton()
        fps = float(z["fps"])
        if not np.isfinite(fps) or fps <= 0:
            raise MotionDataError(f"{path}: field 'fps' is {fps}; it must be a positive number")
        t = int(z["root_pos"].shape[0])
        shapes = {"root_pos": (t, 3), "root_rot": (t, 4), "dof_pos": (t, skel.num_dof)}
        for opt, shp in (("root_lin_vel", (t, 3)), ("root_ang_vel", (t, 3)), ("dof_vel", (t, skel.num_dof))):
            if opt in z.files:
                shapes[opt] = shp
        arrays = {}
        for key, shp in shapes.items():
            a = np.asarray(z[key], dtype=np.float64)
            if a.shape != shp:
                raise MotionDataError(f"{path}: field {key!r} has shape {a.shape}; expected {shp} for {character.name}")
            bad = np.argwhere(~np.isfinite(a))
            if len(bad):
                raise MotionDataError(f"{path}: frame {bad[0][0]}: field {key!r} is not finite")
            arrays[key] = a
        names = tuple(str(n) for n in z["joint_names"])
        if names != skel.dof_joint_names:
            raise MotionDataError(
                f"{path}: field 'joint_names' {names} does not match {character.name}'s {skel.dof_joint_names}"
            )
        loop = bool(z["loop"]) if "loop" in z.files else False
    if t < 2:
        raise MotionDataError(f"{path}: needs at least 2 frames, got {t}")
    norms = np.linalg.norm(arrays["root_rot"], axis=-1)
    if (np.abs(norms - 1) > 0.02).any():
        i = int(np.argmax(np.abs(norms - 1) > 0.02))
        raise MotionDataError(
            f"{path}: frame {i}: field 'root_rot' has norm {norms[i]:.4f}; expected a unit quaternion"
        )
    return MotionClip(
        name=path.stem,
        source=str(path),
        character=character,
        loop=loop,
        frame_dt=np.full(t - 1, 1.0 / fps),
        root_pos=arrays["root_pos"],
        root_rot=arrays["root_rot"] / norms[:, None],
        dof_pos=arrays["dof_pos"],
        root_lin_vel=arrays.get("root_lin_vel"),
        root_ang_vel=arrays.get("root_ang_vel"),
        dof_vel=arrays.get("dof_vel"),
    )
