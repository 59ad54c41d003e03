"""Travel, tempo and physical plausibility of a motion, as pure functions of arrays.

The AMP pose error is root-relative and heading-local: a walk on the spot scores 0 and a
slowed-down clip scores well. These numbers catch what it cannot:

- ``travel_speed``: net horizontal root travel per second (a walk on the spot: 0);
- ``foot_contacts`` / ``touchdown_rate``: foot-strike frequency (a clip at half speed: half),
  with landing and lift-off heights from the motion's own foot heights (``contact_thresholds``),
  so that a gait with low foot clearance still counts its steps;
- ``foot_swing``: how high the feet lift (a shuffle lifts them a fraction of the clip's height);
- ``foot_skate``: horizontal speed of feet while they are on the ground;
- ``penetration``: depth of the feet's lowest points below the floor (z = 0);
- ``jerk``: mean magnitude of the third time derivative of body positions.

Each is computed the same way for the policy and for its reference clip, and the two are
reported side by side. Inputs are numpy arrays (anything ``np.asarray`` accepts), world frame,
z up, metres; ``dt`` is the time between frames in seconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _arr(x: Any, ndim: int, name: str, last: int | None = None) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != ndim or (last is not None and a.shape[-1] != last):
        want = f"{ndim}-d" + (f" with last dimension {last}" if last is not None else "")
        raise ValueError(f"{name} must be {want}, got shape {a.shape}")
    return a


def travel_speed(root_pos: Any, dt: float) -> float:
    """Net horizontal root travel per second, ``|p_xy[T-1] - p_xy[0]| / ((T - 1) dt)``.

    Args:
        root_pos: ``[T, 3]`` root positions, ``T >= 2``.
        dt: seconds between frames.

    Returns:
        Metres per second (0 for a walk on the spot; a circle walked once also scores 0).
    """
    p = _arr(root_pos, 2, "root_pos", 3)
    if p.shape[0] < 2:
        raise ValueError(f"travel_speed needs at least 2 frames, got {p.shape[0]}")
    return float(np.linalg.norm(p[-1, :2] - p[0, :2]) / ((p.shape[0] - 1) * dt))


def facing_travel_speed(root_pos: Any, facing: Any, dt: float) -> float:
    """:func:`travel_speed` signed by the way the motion faces: negative where it travels backwards.

    Args:
        root_pos: ``[T, 3]`` root positions, ``T >= 2``.
        facing: ``[T]`` facing angle about z (radians) of each frame.
        dt: seconds between frames.

    Returns:
        m/s, negative where the net travel points away from the mean facing direction (a backwards gait,
        or a forwards one beside a backwards clip); positive where the facing has no mean (a full spin).
    """
    p, a = _arr(root_pos, 2, "root_pos", 3), np.asarray(facing, dtype=np.float64)
    way = np.array([np.cos(a).mean(), np.sin(a).mean()])
    ahead = float(np.dot(p[-1, :2] - p[0, :2], way))
    return -travel_speed(p, dt) if ahead < 0 else travel_speed(p, dt)


def contact_thresholds(
    height: Any, low: float = 0.25, high: float = 0.5, min_swing: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Per-foot hysteresis heights from a motion's own foot heights.

    With ``h0`` the 2nd and ``h1`` the 98th percentile of a foot's height, the foot lands below
    ``h0 + low (h1 - h0)`` and lifts off above ``h0 + high (h1 - h0)``. A foot whose swing
    ``h1 - h0`` is below ``min_swing`` never lands or lifts (``-inf`` / ``+inf``): it does not step.

    Args:
        height: ``[T, F]`` heights of ``F`` foot bodies (m).
        low: landing fraction of the height range.
        high: lift-off fraction of the height range (``> low``).
        min_swing: smallest swing (m) that counts as stepping.

    Returns:
        ``(land [F], lift [F])`` heights in metres.
    """
    h = _arr(height, 2, "height")
    if not 0.0 <= low < high <= 1.0:
        raise ValueError(f"need 0 <= low < high <= 1, got low={low}, high={high}")
    h0, h1 = foot_swing(h)
    steps = (h1 - h0) >= min_swing
    return np.where(steps, h0 + low * (h1 - h0), -np.inf), np.where(steps, h0 + high * (h1 - h0), np.inf)


def foot_swing(height: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(low [F], high [F])``: the 2nd and 98th percentile of each foot's height (m), its swing's ends.

    ``high - low`` is the foot clearance of a gait: a shuffle's is a fraction of a walk's.
    """
    h = _arr(height, 2, "height")
    return np.percentile(h, 2, axis=0), np.percentile(h, 98, axis=0)


def foot_contacts(height: Any, land: Any, lift: Any) -> np.ndarray:
    """Kinematic foot contact with hysteresis.

    A foot is in contact from the frame its height drops below ``land`` until the frame it
    rises above ``lift``; at frame 0 it is in contact if it is below the midpoint.

    Args:
        height: ``[T, F]`` foot heights (m).
        land: ``[F]`` landing heights.
        lift: ``[F]`` lift-off heights (``>= land``).

    Returns:
        ``[T, F]`` bool contact flags.
    """
    h = _arr(height, 2, "height")
    lo, hi = np.broadcast_to(np.asarray(land, dtype=np.float64), h.shape[1:]), np.asarray(lift, dtype=np.float64)
    hi = np.broadcast_to(hi, h.shape[1:])
    out = np.zeros(h.shape, dtype=bool)
    steps = np.isfinite(lo) & np.isfinite(hi)  # a foot that does not step is never in contact
    mid = 0.5 * (np.where(steps, lo, 0.0) + np.where(steps, hi, 0.0))
    state = steps & (h[0] < mid)
    for t in range(h.shape[0]):
        state = np.where(state, h[t] <= hi, h[t] < lo)
        out[t] = state
    return out


def touchdown_rates(contact: Any, dt: float) -> np.ndarray:
    """Each foot's strikes per second: its transitions from off the ground to on it.

    Args:
        contact: ``[T, F]`` bool contact flags, ``T >= 2``.
        dt: seconds between frames.

    Returns:
        ``[F]`` strikes per second.
    """
    c = np.asarray(contact, dtype=bool)
    if c.ndim != 2 or c.shape[0] < 2:
        raise ValueError(f"contact must be [T >= 2, F], got shape {c.shape}")
    return np.asarray((~c[:-1] & c[1:]).sum(axis=0) / ((c.shape[0] - 1) * dt), dtype=np.float64)


def touchdown_rate(contact: Any, dt: float) -> float:
    """Foot strikes per second, summed over feet (:func:`touchdown_rates`; a walk has two per gait cycle)."""
    return float(touchdown_rates(contact, dt).sum())


def foot_skate(foot_pos: Any, contact: Any, dt: float) -> float:
    """Mean horizontal foot speed over the steps where the foot is in contact at both ends.

    Args:
        foot_pos: ``[T, F, 3]`` foot positions.
        contact: ``[T, F]`` bool contact flags.
        dt: seconds between frames.

    Returns:
        Metres per second (0 for feet that stay planted; NaN if no foot is ever in contact
        for two frames in a row).
    """
    p = _arr(foot_pos, 3, "foot_pos", 3)
    c = np.asarray(contact, dtype=bool)
    if c.shape != p.shape[:2]:
        raise ValueError(f"contact shape {c.shape} does not match foot_pos {p.shape[:2]}")
    speed = np.linalg.norm(p[1:, :, :2] - p[:-1, :, :2], axis=-1) / dt  # [T-1, F]
    both = c[1:] & c[:-1]
    return float(speed[both].mean()) if both.any() else float("nan")


def penetration(lowest_z: Any) -> float:
    """Mean depth below the floor of each foot's lowest point, over frames and feet.

    Args:
        lowest_z: ``[T, F]`` height of each foot's lowest geometry point (m).

    Returns:
        ``mean(max(0, -z))`` in metres.
    """
    z = _arr(lowest_z, 2, "lowest_z")
    return float(np.maximum(0.0, -z).mean())


def jerk(body_pos: Any, dt: float) -> float:
    """Mean jerk magnitude ``mean ||x[t+3] - 3 x[t+2] + 3 x[t+1] - x[t]|| / dt^3`` over bodies.

    Args:
        body_pos: ``[T, J, 3]`` body positions, ``T >= 4``.
        dt: seconds between frames.

    Returns:
        Metres per second cubed.
    """
    x = _arr(body_pos, 3, "body_pos", 3)
    if x.shape[0] < 4:
        raise ValueError(f"jerk needs at least 4 frames, got {x.shape[0]}")
    d3 = x[3:] - 3.0 * x[2:-1] + 3.0 * x[1:-2] - x[:-3]
    return float(np.linalg.norm(d3, axis=-1).mean() / dt**3)


def box_lowest_z(center: Any, rot: Any, half_size: Any) -> np.ndarray:
    """Height of the lowest corner of oriented boxes.

    For a box with centre ``c``, rotation matrix ``R`` and half-extents ``s``, the lowest
    corner lies at ``c_z - sum_k |R[2, k]| s_k``.

    Args:
        center: ``[..., 3]`` box centres.
        rot: ``[..., 3, 3]`` box rotation matrices (box frame to world).
        half_size: ``[..., 3]`` half-extents (broadcast against the leading dimensions).

    Returns:
        ``[...]`` heights in metres.
    """
    c, r = np.asarray(center, dtype=np.float64), np.asarray(rot, dtype=np.float64)
    return np.asarray(c[..., 2] - (np.abs(r[..., 2, :]) * np.asarray(half_size, dtype=np.float64)).sum(-1))
