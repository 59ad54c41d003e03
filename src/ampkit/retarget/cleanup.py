"""Clean-up after IK: feet on the ground in their contact phases, planted feet that do not slide, no penetration.

Heights are distances from MuJoCo's floor to each foot's collision geoms (``mj_geomDistance``), so
they hold for boxes, spheres and capsules alike. A foot is in contact in a frame when it is within
``contact_height`` of its own lowest height over the clip and moves horizontally slower than
``contact_speed``. Then, in order:

1. **ground**: the whole motion is shifted vertically so that the median height of the feet in
   contact is 0 (the clip's soles on the floor, whatever the new character's foot geometry);
2. **pin**: in each contact phase (a run of contact frames of one foot; in a looping clip a run that
   ends the clip and one that starts it are one phase) the foot's IK target is fixed at the phase's
   mean horizontal position, on the floor, with weight ``pin_weight``, and IK is solved again: foot
   skate removed;
3. **penetration**: a frame whose lowest foot point still lies below the floor is lifted by that depth.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ampkit.errors import ConfigError
from ampkit.retarget.ik import IKConfig, IKTargets, body_ids, solve_ik
from ampkit.sim.ground import body_floor_distance


@dataclass(frozen=True)
class CleanupConfig:
    """Which clean-up steps run and their thresholds."""

    contact_height: float = 0.02
    """A foot within this many metres of its lowest height over the clip may be in contact."""
    contact_speed: float = 0.3
    """... if it also moves horizontally slower than this (m/s)."""
    seam: float = 0.05
    """In a looping clip, a contact phase over the wrap is one phase only for a foot whose last position lies
    within this many metres of its first, one loop on (the Laikago's translating clips: 10-49 mm at 30 fps;
    dog_spin, which turns as it loops: 0.27-0.38 m)."""
    pin_weight: float = 100.0
    """IK weight of a pinned foot (the root's default is 10, other bodies 1). Measured on the humanoid's walk
    through a Mixamo-named BVH: foot skate 42 -> 13 mm/s at 10, -> 4.6 mm/s at 100, for the same 7 mm mean
    change of the body positions."""
    ground: bool = True
    """Shift the motion so that feet in contact touch the floor."""
    pin: bool = True
    """Pin feet in their contact phases (re-solves IK)."""
    lift: bool = True
    """Lift frames whose feet penetrate the floor."""

    def __post_init__(self) -> None:
        if self.contact_height < 0 or self.contact_speed <= 0 or self.pin_weight <= 0 or self.seam < 0:
            raise ConfigError(f"CleanupConfig: need contact_height >= 0, contact_speed > 0, pin_weight > 0, seam >= 0 "
                              f"({self})")  # fmt: skip


def foot_geometry(model: Any, qpos: np.ndarray, feet: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """``(position [T, F, 3], height [T, F])``: each foot body's origin and its geoms' distance to the floor."""
    import mujoco

    height = body_floor_distance(model, qpos, feet)
    if np.isinf(height).any():
        raise ConfigError("clean-up: a foot body has no collision geom")
    d = mujoco.MjData(model)
    pos = np.zeros((len(qpos), len(feet), 3))
    for t, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        pos[t] = d.xpos[feet]
    return pos, height


def horizontal_speed(pos: np.ndarray, dt: float) -> np.ndarray:
    """``[T, F]`` horizontal speed of ``pos [T, F, 3]`` by central differences (one-sided at the ends)."""
    if len(pos) < 2:
        return np.zeros(pos.shape[:2])
    v = np.gradient(pos[..., :2], dt, axis=0)
    return np.asarray(np.linalg.norm(v, axis=-1))


def contacts(height: np.ndarray, speed: np.ndarray, cfg: CleanupConfig) -> np.ndarray:
    """``[T, F]`` bool: near the foot's own lowest height and slow (see the module docstring)."""
    return (height <= height.min(axis=0, keepdims=True) + cfg.contact_height) & (speed < cfg.contact_speed)


def runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """``(start, end)`` (end exclusive) of each run of True in ``flags [T]``."""
    edges = np.diff(np.concatenate(([0], flags.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def phases(flags: np.ndarray, loop: bool = False) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each contact phase of ``flags [T]`` as ``(frames, wrapped)``: its frames, and which lie one loop on.

    In a looping clip the last frame and the first are the same instant (the library wraps from one to the
    other), so a run that ends the clip and one that starts it are one phase: its frames are the last run's,
    then the first run's, and those of the first run are ``wrapped``. Without ``loop`` (or when every frame
    is in contact) the phases are the :func:`runs` and nothing is wrapped.
    """
    spans = runs(flags)
    out = [(np.arange(a, b), np.zeros(b - a, dtype=bool)) for a, b in spans]
    n = len(flags)
    if loop and len(spans) > 1 and spans[0][0] == 0 and spans[-1][1] == n:
        (first, _), (last, _) = out[0], out[-1]
        merged = (np.concatenate((last, first)), np.concatenate((np.zeros(len(last), bool), np.ones(len(first), bool))))
        out = [merged] + out[1:-1]
    return out


def pinned_targets(targets: IKTargets, feet: list[int], pos: np.ndarray, height: np.ndarray, contact: np.ndarray,
                   weight: float, loop_offset: np.ndarray | None = None,
                   seam: float = np.inf) -> IKTargets:  # fmt: skip
    """``targets`` with each foot (index into ``targets.bodies``) fixed on the floor in its contact phases.

    ``loop_offset`` (``[2]``, a looping clip's horizontal travel from its first frame to its last) joins a phase
    that runs over the loop's end (:func:`phases`): its frames at the clip's start lie one loop later, so they
    are pinned ``loop_offset`` behind the frames at its end, and the foot does not jump where the clip wraps.
    A foot whose last position lies more than ``seam`` (m) from its first one loop on keeps two phases there: the
    clip does not close there (a spin turns as it loops).
    """
    p = targets.positions.copy()
    t_len, k = p.shape[:2]
    w = np.broadcast_to(np.ones(k) if targets.weights is None else targets.weights, (t_len, k)).copy()
    shift = np.zeros(2) if loop_offset is None else np.asarray(loop_offset, dtype=float)
    gap = np.linalg.norm(pos[-1, :, :2] - pos[0, :, :2] - shift, axis=-1)  # [F]: each foot's jump at the wrap
    for f, i in enumerate(feet):
        for frames, wrapped in phases(contact[:, f], loop_offset is not None and bool(gap[f] <= seam)):
            ahead = wrapped[:, None] * shift  # [n, 2]: where the wrapped frames lie in the next loop
            p[frames, i, :2] = (pos[frames, f, :2] + ahead).mean(axis=0) - ahead
            p[frames, i, 2] = (pos[frames, f, 2] - height[frames, f]).mean()  # the origin's height with the sole at 0
            w[frames, i] = weight
    return replace(targets, positions=p, weights=w)


@dataclass
class CleanupResult:
    """The cleaned trajectory and what changed."""

    qpos: np.ndarray
    """``[T, nq]`` MuJoCo positions."""
    contact: np.ndarray
    """``[T, F]`` contact flags of the feet (from the motion before clean-up)."""
    ground_shift: float
    """Metres added to every frame's height (step 1)."""
    lifted_frames: int
    """Frames lifted out of the floor (step 3)."""


def clean_up(
    spec_model: tuple[Any, Any], targets: IKTargets, qpos: np.ndarray, dt: float, feet: tuple[str, ...],
    config: CleanupConfig | None = None, ik: IKConfig | None = None, progress: bool = False, loop: bool = False,
) -> CleanupResult:  # fmt: skip
    """Run the clean-up steps on an IK solution ``qpos [T, nq]`` of ``targets``.

    Args:
        spec_model: ``(CharacterSpec, MjModel)`` of the character.
        targets: the IK targets ``qpos`` was solved for (feet among its bodies are pinned).
        qpos: the IK solution.
        dt: seconds between frames.
        feet: the foot bodies (their geoms touch the floor).
        config: clean-up settings.
        ik: IK settings for the re-solve.
        progress: show the re-solve's progress bar.
        loop: the clip loops (its last frame is its first, one loop on): contact phases over the wrap are one.
    """
    spec, model = spec_model
    cfg = config or CleanupConfig()
    q = qpos.copy()
    foot_ids = body_ids(model, feet)
    pos, height = foot_geometry(model, q, foot_ids)
    contact = contacts(height, horizontal_speed(pos, dt), cfg)
    shift = 0.0
    if cfg.ground and contact.any():
        shift = -float(np.median(height[contact]))
        q[:, 2] += shift
        pos[..., 2] += shift
        height += shift
        p = targets.positions.copy()
        p[..., 2] += shift
        targets = replace(targets, positions=p)
    if cfg.pin and contact.any():
        idx = [targets.bodies.index(n) if n in targets.bodies else -1 for n in feet]
        if min(idx) < 0:  # a foot without a target gets one: where it is
            extra = [n for n, i in zip(feet, idx, strict=True) if i < 0]
            ex_pos = pos[:, [feet.index(n) for n in extra]]
            w = np.broadcast_to(np.ones(len(targets.bodies)) if targets.weights is None else targets.weights,
                                (len(q), len(targets.bodies)))  # fmt: skip
            rot = None if targets.rotations is None else np.concatenate(
                [targets.rotations, np.full((len(q), len(extra), 4), np.nan)], axis=1)  # fmt: skip
            targets = IKTargets(targets.bodies + tuple(extra), np.concatenate([targets.positions, ex_pos], axis=1),
                                rot, np.concatenate([w, np.zeros((len(q), len(extra)))], axis=1))  # fmt: skip
            idx = [targets.bodies.index(n) for n in feet]
        offset = q[-1, :2] - q[0, :2] if loop else None  # the root's travel over one loop (free joint first)
        pinned = pinned_targets(targets, idx, pos, height, contact, cfg.pin_weight, offset, cfg.seam)
        q = solve_ik(spec, pinned, ik, model=model, init_qpos=q[0], progress=progress).qpos
    lifted = 0
    if cfg.lift:
        _, h = foot_geometry(model, q, foot_ids)
        depth = np.maximum(0.0, -h.min(axis=1))
        q[:, 2] += depth
        lifted = int((depth > 0).sum())
    return CleanupResult(q, contact, shift, lifted)
