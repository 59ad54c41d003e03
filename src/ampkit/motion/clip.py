"""One motion clip in ampkit's world: z-up metres, (w, x, y, z) quaternions, the skeleton's DoF layout."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ampkit.characters import CHARACTERS, CharacterSpec, get_character, pybullet_data_path, registered_name
from ampkit.errors import ConfigError, MotionDataError

#: Largest magnitude a reader accepts for any stored number (metres, radians, seconds, m/s, rad/s).
#: No motion comes near it, and it keeps finite differences (``2e6 / MIN_FRAME_DT``) finite.
MAX_ABS_VALUE = 1e6
#: Shortest accepted time between frames (1 MHz), so frame rates and velocities stay finite.
MIN_FRAME_DT = 1e-6


def frames_at(seconds: float, fps: float) -> int:
    """Frames at times ``k / fps`` from 0 to ``seconds``; a hundredth of a frame of slack keeps the end frame.

    Resampling a clip or a source motion and checking a requested rate all count frames this way, so that
    the count checked before a resample is the count it writes (2 frames of 0.0332 s at 30 fps make 2).
    """
    return int(math.floor(seconds * fps + 0.01)) + 1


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


def check_clip(clip: MotionClip) -> MotionClip:
    """The readers' last check: shapes agree and nothing is NaN/inf or out of range; returns ``clip``.

    Raises:
        MotionDataError: naming the clip's source, the field and the first bad frame.
    """
    t, ndof = clip.num_frames, clip.character.skeleton().num_dof
    where = f"{clip.source}: field"
    if t < 2:
        raise MotionDataError(f"{where} 'root_pos' holds {t} frame(s); a clip needs at least 2")
    fields = {"frame_dt": (t - 1,), "root_pos": (t, 3), "root_rot": (t, 4), "dof_pos": (t, ndof)}
    fields.update(root_lin_vel=(t, 3), root_ang_vel=(t, 3), dof_vel=(t, ndof))
    for name, shape in fields.items():
        a = getattr(clip, name)
        if a is None:
            continue
        if a.shape != shape:
            raise MotionDataError(f"{where} {name!r} has shape {a.shape}; expected {shape} for {clip.character.name}")
        bad = ~np.isfinite(a) | (np.abs(a) > MAX_ABS_VALUE)
        if bad.any():
            idx = tuple(np.argwhere(bad)[0])
            raise MotionDataError(
                f"{clip.source}: frame {idx[0]}: field {name!r} holds {a[idx]} after conversion; "
                f"values must be finite and within +-{MAX_ABS_VALUE:g} (fix the file)"
            )
    if (clip.frame_dt < MIN_FRAME_DT).any():
        i = int(np.argmax(clip.frame_dt < MIN_FRAME_DT))
        raise MotionDataError(
            f"{clip.source}: frame {i}: field 'frame_dt' is {clip.frame_dt[i]} s; frames must be at least "
            f"{MIN_FRAME_DT:g} s apart (fix the durations or the fps)"
        )
    norms = np.linalg.norm(clip.root_rot, axis=1)
    if (np.abs(norms - 1.0) > 1e-9).any():
        i = int(np.argmax(np.abs(norms - 1.0) > 1e-9))
        raise MotionDataError(f"{clip.source}: frame {i}: field 'root_rot' has norm {norms[i]}; expected 1")
    return clip


def is_file(path: Path) -> bool:
    """``path.is_file()``, but False (not OSError) for a name the OS cannot even look up (too long)."""
    try:
        return path.is_file()
    except OSError:
        return False


def _is_zip(path: Path) -> bool:
    """Whether the file starts as a zip archive does (an .npz is one)."""
    try:
        with path.open("rb") as f:
            return f.read(4) == b"PK\x03\x04"
    except OSError:
        return False


def shipped_clips() -> dict[str, Path]:
    """The clips that pybullet ships, by name, for every registered character."""
    return {name: path for name, (path, _) in _shipped().items()}


def _shipped() -> dict[str, tuple[Path, CharacterSpec]]:
    """Each shipped clip's path and the character whose ``clip_glob`` found it."""
    data = pybullet_data_path()
    out: dict[str, tuple[Path, CharacterSpec]] = {}
    for spec in CHARACTERS.values():  # built-ins first; a clip belongs to the first character that claims it
        for p in sorted(data.glob(spec.clip_glob)) if spec.clip_glob else ():
            out.setdefault(p.stem, (p, spec))
    return out


def resolve_clip(name_or_path: str | Path) -> Path:
    """Turn a shipped clip's name (``humanoid3d_walk``) or a path into an existing file path."""
    p = Path(name_or_path)
    if is_file(p):
        return p
    clips = shipped_clips()
    if str(name_or_path) in clips:
        return clips[str(name_or_path)]
    from ampkit.motion.formats.dog_json import CLIP_NAMES

    raise MotionDataError(
        f"{name_or_path}: no such file, and not a shipped clip name (shipped: {', '.join(sorted(clips))}; "
        f"from motion_imitation: {', '.join(CLIP_NAMES)}; any of them + '_planted' for planted feet)"
    )


def load_clip(name_or_path: str | Path, character: str | CharacterSpec | None = None) -> MotionClip:
    """Load a clip from a shipped name, a DeepMimic ``.txt``/``.json`` or an ampkit ``.npz``.

    Shipped names are pybullet's clips (:func:`shipped_clips`) and motion_imitation's Laikago clips
    (``dog_trot`` ...: :data:`ampkit.motion.formats.dog_json.CLIP_NAMES`, read from its source archive);
    derived names are another character's clip retargeted (``a1_dog_trot``: :mod:`ampkit.retarget.pipeline`) or
    a clip with its planted feet's drift taken out (``dog_trot_planted``: :mod:`ampkit.motion.planted`);
    an existing file of the same name wins.

    Args:
        name_or_path: clip name or file path.
        character: character name or spec; default: inferred from the file.

    Raises:
        MotionDataError: the file is missing or malformed (the message names file, frame, field).
        ConfigError: ``character`` names no registered character.
    """
    from ampkit.motion.formats import deepmimic, dog_json, npz
    from ampkit.motion.planted import is_planted_name, planted_clip
    from ampkit.retarget.pipeline import derived_clip, is_derived

    if isinstance(character, str):  # a robot of one's own may come as its TOML file
        character = registered_name(character)
    if isinstance(character, str) and character not in CHARACTERS:
        raise ConfigError(f"{name_or_path}: character {character!r} is unknown; pass one of {sorted(CHARACTERS)}")
    spec = get_character(character) if isinstance(character, str) else character
    name = name_or_path if isinstance(name_or_path, str) and not is_file(Path(name_or_path)) else None
    # another character's clip retargeted (ampkit.retarget), or a clip with its planted feet's drift taken out
    if name is not None:
        make = derived_clip if is_derived(name) else planted_clip if is_planted_name(name) else None
        if make is not None:
            clip = make(name)
            if spec is not None and spec.name != clip.character.name:
                raise ConfigError(f"{name} animates {clip.character.name!r}, not {spec.name!r}")
            return clip
    dog = name is not None and name in dog_json.CLIP_NAMES
    path = None if dog else resolve_clip(name_or_path)
    if path is None:
        return dog_json.load_dog_clip(str(name_or_path), spec)
    if path.suffix.lower() == ".npz" or _is_zip(path):  # an .npz under another name, too
        return npz.load_npz(path, spec)
    if path.suffix.lower() == ".bvh":
        raise MotionDataError(
            f"{path}: a BVH file is a skeleton of its own, not a clip of a character; retarget it first: "
            f"`ampkit motion import {path} -o {path.with_suffix('.npz').name}`, then give the .npz"
        )
    if name is not None and name in (shipped := _shipped()):  # a shipped clip animates the character that ships it
        if spec is not None and spec.name != shipped[name][1].name:
            raise ConfigError(f"{name} animates {shipped[name][1].name!r}, not {spec.name!r}")
        spec = shipped[name][1]
    return deepmimic.load_deepmimic(path, spec)
