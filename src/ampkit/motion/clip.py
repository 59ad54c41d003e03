"""One motion clip in ampkit's world: z-up metres, (w, x, y, z) quaternions, the skeleton's DoF layout."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ampkit.characters import CHARACTERS, CharacterSpec, get_character, pybullet_data_path
from ampkit.errors import MotionDataError


@dataclass(frozen=True)
class MotionClip:
    """Key frames of one clip. Frame ``i`` is at time ``frame_times[i]``."""

    name: str
    """Clip name (the file stem)."""
    source: str
    """Where it was read from."""
    character: CharacterSpec
    """The character it animates."""
    loop: bool
    """Whether it wraps (DeepMimic ``"Loop": "wrap"``), carrying the root offset across cycles."""
    frame_dt: np.ndarray
    """``[T - 1]`` seconds from each frame to the next (all > 0)."""
    root_pos: np.ndarray
    """``[T, 3]`` root link origin, world frame."""
    root_rot: np.ndarray
    """``[T, 4]`` root link rotation, unit (w, x, y, z)."""
    dof_pos: np.ndarray
    """``[T, ndof]`` joint coordinates (exp map for ball joints, angle for hinges)."""
    root_lin_vel: np.ndarray | None = None
    """``[T, 3]`` stored root linear velocity (world); None: finite differences."""
    root_ang_vel: np.ndarray | None = None
    """``[T, 3]`` stored root angular velocity (world); None: finite differences."""
    dof_vel: np.ndarray | None = None
    """``[T, ndof]`` stored joint velocities; None: finite differences."""

    @property
    def num_frames(self) -> int:
        """Number of key frames."""
        return int(self.root_pos.shape[0])

    @property
    def frame_times(self) -> np.ndarray:
        """``[T]`` time of each frame, starting at 0."""
        return np.concatenate(([0.0], np.cumsum(self.frame_dt)))

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame (one cycle, for looping clips)."""
        return float(self.frame_dt.sum())

    @property
    def fps(self) -> float:
        """Mean frame rate."""
        return (self.num_frames - 1) / self.duration

    @property
    def num_dof(self) -> int:
        """Joint DoF (root excluded)."""
        return int(self.dof_pos.shape[1])


def shipped_clips() -> dict[str, Path]:
    """The clips that pybullet ships, by name, for every registered character."""
    data = pybullet_data_path()
    out: dict[str, Path] = {}
    for spec in CHARACTERS.values():
        for p in sorted(data.glob(spec.clip_glob)):
            out[p.stem] = p
    return out


def resolve_clip(name_or_path: str | Path) -> Path:
    """Turn a shipped clip's name (``humanoid3d_walk``) or a path into an existing file path."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    clips = shipped_clips()
    if str(name_or_path) in clips:
        return clips[str(name_or_path)]
    raise MotionDataError(
        f"{name_or_path}: no such file, and not a shipped clip name (shipped: {', '.join(sorted(clips))})"
    )


def load_clip(name_or_path: str | Path, character: str | CharacterSpec | None = None) -> MotionClip:
    """Load a clip from a shipped name, a DeepMimic ``.txt``/``.json`` or an ampkit ``.npz``.

    Args:
        name_or_path: clip name or file path.
        character: character name or spec; default: inferred from the file.

    Raises:
        MotionDataError: the file is missing or malformed (the message names file, frame, field).
    """
    from ampkit.motion.formats import deepmimic, npz

    path = resolve_clip(name_or_path)
    spec = get_character(character) if isinstance(character, str) else character
    if path.suffix == ".npz":
        return npz.load_npz(path, spec)
    return deepmimic.load_deepmimic(path, spec)
