"""Inverse kinematics on a character's MuJoCo model: body-position (and orientation) targets -> joint trajectory.

Each frame solves, by damped least squares on MuJoCo's body Jacobians (``mj_jacBody``),

    min_dv  sum_k w_k ||p_k + Jp_k dv - p*_k||^2 + r w_k ||Jr_k dv - log(q*_k q_k^-1)||^2
            + damping ||dv||^2 + smooth ||dv - d_prev||^2

for ``iterations`` Gauss-Newton steps, where ``dv`` is a ``qvel``-space step applied with
``mj_integratePos`` and ``d_prev`` the step that would return to the previous frame's solution
(temporal smoothing; each frame starts from the previous one). Limited hinges are clamped into
their range after every step. A target rotation whose quaternion is NaN has no orientation term.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ampkit import rotations as R
from ampkit.characters import CharacterSpec
from ampkit.errors import ConfigError


@dataclass(frozen=True)
class IKConfig:
    """How hard the solver works and what it trades off."""

    iterations: int = 40
    """Gauss-Newton steps per frame (the first frame gets 5x as many, from the rest pose)."""
    damping: float = 1e-4
    """Levenberg damping on ``||dv||^2`` (m^2 per unit of qvel)."""
    rotation_weight: float = 0.1
    """Weight of an orientation error in rad^2 against a position error in m^2 (0.1: 1 rad ~ 0.32 m)."""
    smooth: float = 1e-3
    """Pull towards the previous frame's solution (temporal smoothing); 0: none."""
    tolerance: float = 1e-4
    """Stop a frame's iterations once the step's norm is below this (rad or m; 1e-7 changed the humanoid
    walk's self-retargeting by under 0.01 mm and took twice as long)."""

    def __post_init__(self) -> None:
        if self.iterations < 1 or self.damping <= 0 or self.rotation_weight < 0 or self.smooth < 0:
            raise ConfigError(f"IKConfig: need iterations >= 1, damping > 0, weights >= 0 (got {self})")


@dataclass(frozen=True)
class IKTargets:
    """Per-frame world targets for some of a character's bodies."""

    bodies: tuple[str, ...]
    """``K`` body names of the character (its skeleton's links)."""
    positions: np.ndarray
    """``[T, K, 3]`` target positions of the body frames' origins (m, z-up world)."""
    rotations: np.ndarray | None = None
    """``[T, K, 4]`` target rotations (w, x, y, z); NaN rows, or None, leave orientation free."""
    weights: np.ndarray | None = None
    """``[K]`` weight per body, or ``[T, K]`` per frame and body (None: all 1)."""

    def __post_init__(self) -> None:
        t, k = self.positions.shape[:2]
        if self.positions.shape != (t, k, 3) or len(self.bodies) != k or t < 1:
            raise ConfigError(f"IKTargets: positions {self.positions.shape} must be [T >= 1, {len(self.bodies)}, 3]")
        if self.rotations is not None and self.rotations.shape != (t, k, 4):
            raise ConfigError(f"IKTargets: rotations {self.rotations.shape} must be [{t}, {k}, 4]")
        if self.weights is not None and (self.weights.shape not in ((k,), (t, k)) or (self.weights < 0).any()):
            raise ConfigError(f"IKTargets: weights must be [{k}] or [{t}, {k}] and >= 0, got {self.weights.shape}")


@dataclass
class IKResult:
    """The solved trajectory and how well it meets the targets."""

    qpos: np.ndarray
    """``[T, nq]`` MuJoCo positions."""
    position_error: np.ndarray
    """``[T, K]`` distance from each body to its target after solving (m)."""


def body_ids(model: Any, names: tuple[str, ...]) -> list[int]:
    """MuJoCo body ids of ``names``; ConfigError naming a missing one."""
    import mujoco

    ids = [int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)) for n in names]
    missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
    if missing:
        raise ConfigError(f"retarget: the character has no bodies {missing}")
    return ids


def limited_hinges(model: Any) -> list[tuple[str, int, float, float]]:
    """``(name, qpos address, low, high)`` of every hinge with a range."""
    import mujoco

    out = []
    for j in range(model.njnt):
        if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE) and bool(model.jnt_limited[j]):
            lo, hi = (float(x) for x in model.jnt_range[j])
            out.append((mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j), int(model.jnt_qposadr[j]), lo, hi))
    return out


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """World-frame axis-angle ``[..., 3]`` that turns ``current [..., 4]`` into ``target [..., 4]`` (shortest way)."""
    d = R.quat_canonical(R.quat_mul(target, R.quat_conj(current)))
    axis, angle = R.quat_to_axis_angle(d)
    return np.asarray(axis * np.asarray(angle)[..., None], dtype=np.float64)


def solve_ik(
    spec: CharacterSpec, targets: IKTargets, config: IKConfig | None = None, model: Any = None,
    init_qpos: np.ndarray | None = None, progress: bool = False,
) -> IKResult:  # fmt: skip
    """Joint trajectory of ``spec`` meeting ``targets`` frame by frame (see the module docstring).

    Args:
        spec: the character.
        targets: ``T`` frames of body targets.
        config: solver settings.
        model: the character's ``MjModel`` (default: :func:`ampkit.characters.mjcf.load_model`).
        init_qpos: ``[nq]`` start of the first frame (default: the model's rest pose with its root at
            the first frame's first target).
        progress: show a progress bar over the frames.

    Returns:
        The ``[T, nq]`` solution, the remaining position errors and the frames clamped at each limit.
    """
    import mujoco

    from ampkit.characters.mjcf import load_model

    cfg = config or IKConfig()
    m = model if model is not None else load_model(spec)
    d = mujoco.MjData(m)
    ids = body_ids(m, targets.bodies)
    t_len, k = targets.positions.shape[:2]
    w_all = np.ones((t_len, k)) if targets.weights is None else np.asarray(targets.weights, dtype=np.float64)
    w_all = np.broadcast_to(w_all, (t_len, k))
    rots = targets.rotations
    hinges = limited_hinges(m)
    q = np.array(m.qpos0, dtype=np.float64) if init_qpos is None else np.array(init_qpos, dtype=np.float64)
    if init_qpos is None and m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE:
        q[:3] = targets.positions[0, 0]
    out, err = np.zeros((t_len, m.nq)), np.zeros((t_len, k))
    prev = q.copy()
    d_prev = np.zeros(m.nv)
    frames: Any = range(t_len)
    if progress:
        from rich.progress import track

        frames = track(frames, description=f"IK on {spec.name}", total=t_len)
    lo_hi = np.array([(h[2], h[3]) for h in hinges]).reshape(-1, 2)
    adrs = np.array([h[1] for h in hinges], dtype=np.int64)
    jac = np.zeros((len(ids), 6, m.nv))  # rows 0-2 position, 3-5 rotation, per body
    for t in frames:
        w = w_all[t]
        live = [i for i in range(k) if w[i] > 0]
        has_rot = [i for i in live if rots is not None and np.isfinite(rots[t, i]).all()]
        wp = np.repeat(w[live], 3)  # [3L] per position row
        wr = np.repeat(cfg.rotation_weight * w[has_rot], 3)
        for _ in range(cfg.iterations * (5 if t == 0 else 1)):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            for i in live:
                mujoco.mj_jacBody(m, d, jac[i, :3], jac[i, 3:], ids[i])
            jp = jac[live, :3].reshape(-1, m.nv)  # [3L, nv]
            e = (targets.positions[t, live] - d.xpos[[ids[i] for i in live]]).reshape(-1)
            h = jp.T @ (wp[:, None] * jp) + (cfg.damping + (cfg.smooth if t else 0.0)) * np.eye(m.nv)
            g = jp.T @ (wp * e)
            if has_rot:
                assert rots is not None
                jr = jac[has_rot, 3:].reshape(-1, m.nv)
                er = rotation_error(rots[t, has_rot], d.xquat[[ids[i] for i in has_rot]]).reshape(-1)
                h += jr.T @ (wr[:, None] * jr)
                g += jr.T @ (wr * er)
            if t:
                mujoco.mj_differentiatePos(m, d_prev, 1.0, q, prev)
                g += cfg.smooth * d_prev
            dv = np.linalg.solve(h, g)
            mujoco.mj_integratePos(m, q, dv, 1.0)
            if len(adrs):
                q[adrs] = np.clip(q[adrs], lo_hi[:, 0], lo_hi[:, 1])
            if np.linalg.norm(dv) < cfg.tolerance:
                break
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        err[t] = np.linalg.norm(targets.positions[t] - d.xpos[ids], axis=-1)
        out[t] = q
        prev = q.copy()
    return IKResult(out, err)
