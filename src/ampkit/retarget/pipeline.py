"""Retarget a clip onto a character: targets (:mod:`.source`), IK (:mod:`.ik`), clean-up (:mod:`.cleanup`).

Also the clips derived this way that ampkit knows by name: ``a1_<clip>`` is the Laikago clip
``<clip>`` (``laikago_walk``, ``dog_trot``, ...) retargeted onto the Unitree A1 (:func:`derived_clip`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ampkit.characters import CharacterSpec, get_character
from ampkit.errors import ConfigError
from ampkit.motion.clip import MotionClip
from ampkit.retarget.cleanup import CleanupConfig, CleanupResult, clean_up
from ampkit.retarget.ik import IKConfig, IKResult, IKTargets, solve_ik
from ampkit.retarget.source import BodyMap, SourceMotion, calibrate_scale, clip_targets, qpos_to_clip, source_from_clip

_LEGS = ("FR", "FL", "RR", "RL")
#: Laikago -> A1: chassis onto trunk, then per leg the hip-pitch axis, the knee and the toe.
#: Toes weigh most; hips and knees only keep the legs' shape (the two robots' proportions differ).
LAIKAGO_TO_A1 = BodyMap(
    pairs=(("chassis", "trunk"),)
    + tuple((f"{g}_{a}", f"{g}_{b}") for g in _LEGS for a, b in (("upper_leg", "upper"), ("lower_leg", "lower")))
    + tuple((f"toe{g}", f"{g}_toe") for g in _LEGS),
    weights=(10.0,) + (0.3,) * 8 + (1.0,) * 4,
)  # fmt: skip
_CLEANUP = CleanupConfig()
#: Derived characters: name prefix -> (source character, body map).
DERIVED: dict[str, tuple[str, BodyMap]] = {"a1": ("laikago", LAIKAGO_TO_A1)}


@dataclass
class Retargeted:
    """A retargeted clip and what it came from."""

    clip: MotionClip
    """The clip on the target character (after clean-up, if any)."""
    scale: float
    """Position scale applied to the source."""
    targets: IKTargets
    """The IK targets (before clean-up)."""
    ik: IKResult
    """The IK solution before clean-up."""
    cleanup: CleanupResult | None
    """What the clean-up did (None: skipped)."""
    model: Any
    """The target's ``MjModel``."""


def feet_of(spec: CharacterSpec) -> tuple[str, ...]:
    """The bodies whose soles touch the ground: foot bodies that are key bodies too (ankles, toes)."""
    feet = tuple(b for b in spec.foot_bodies if b in spec.key_bodies)
    return feet or spec.foot_bodies


def retarget_clip(
    clip: MotionClip | SourceMotion, target: CharacterSpec, body_map: BodyMap, scale: float | None = None,
    ik: IKConfig | None = None, cleanup: CleanupConfig | None = _CLEANUP, name: str | None = None,
    progress: bool = False,
) -> Retargeted:  # fmt: skip
    """``clip`` (a character's clip or any :class:`SourceMotion`) onto ``target``.

    Scaled targets, IK frame by frame, then clean-up (None: none). The result keeps the source's frame
    times and loop flag. ``progress`` shows the IK's progress bars.
    """
    from ampkit.characters.mjcf import load_model

    src = source_from_clip(clip) if isinstance(clip, MotionClip) else clip
    model = load_model(target)
    s = calibrate_scale(src, target, body_map) if scale is None else scale
    tg = clip_targets(src, target, body_map, s)
    res = solve_ik(target, tg, ik, model=model, progress=progress)
    q, done = res.qpos, None
    if cleanup is not None:
        dt = float(np.mean(src.frame_dt)) if len(src.frame_dt) else 1.0 / 30.0
        done = clean_up((target, model), tg, q, dt, feet_of(target), cleanup, ik, progress, src.loop)
        q = done.qpos
    out = qpos_to_clip(target, model, q, src.frame_dt, name or f"{target.name}_{src.name}",
                       f"{src.source} (retargeted)", src.loop)  # fmt: skip
    return Retargeted(out, s, tg, res, done, model)


def is_derived(name: str) -> bool:
    """Whether ``name`` is a derived clip's name (``a1_dog_trot``), not a file or a shipped clip."""
    prefix = name.split("_", 1)[0]
    return prefix in DERIVED and "_" in name and "/" not in name and "." not in name


@functools.lru_cache(maxsize=32)
def derived_clip(name: str) -> MotionClip:
    """Derived clip ``<character>_<source clip>`` (e.g. ``a1_dog_trot``), retargeted and cleaned up once per process.

    Raises:
        ConfigError: no derived character of that prefix. MotionDataError: the source clip is missing.
    """
    from ampkit.motion.clip import load_clip

    prefix, source = name.split("_", 1)
    if prefix not in DERIVED:
        raise ConfigError(f"{name!r}: no derived character {prefix!r}; known: {sorted(DERIVED)}")
    src_char, body_map = DERIVED[prefix]
    clip = load_clip(source, src_char)
    return retarget_clip(clip, get_character(prefix), body_map, name=name).clip
