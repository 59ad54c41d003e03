"""Stance drift: how far a motion's planted feet move along its travel, and the root correction that stops them.

A retargeted clip can skate: its planted feet slide forward, so its root travels further than its legs would carry
a body whose feet grip the floor. Played back on physical feet such a clip covers only part of its own travel
(``benchmarks/pd_playback.py``: the dog clips about 0.8). :func:`stance_drift` measures it; :func:`planted_root`
takes the drift out of the root's path, so that the planted feet stay put on average and the clip travels what its
stride gives (the legs, the heights and the rotations are unchanged).
"""

from __future__ import annotations

import numpy as np

from ampkit.eval.motion_metrics import contact_thresholds


def _planted_steps(foot_pos: np.ndarray, low: float) -> np.ndarray:
    """``[T-1, F]`` bool: foot planted (below ``low`` of its own height range) at both ends of the step."""
    land, _ = contact_thresholds(foot_pos[:, :, 2], low=low)
    planted = foot_pos[:, :, 2] < land
    return planted[1:] & planted[:-1]


def _planted_velocity(foot_pos: np.ndarray, dt: float, low: float) -> tuple[np.ndarray, np.ndarray]:
    """``([T-1, 2] mean horizontal velocity of the planted feet per step (0 where none), [T-1] any planted)``."""
    both = _planted_steps(foot_pos, low)
    v = np.diff(foot_pos[:, :, :2], axis=0) / dt  # [T-1, F, 2]
    n = both.sum(axis=1)
    mean = (v * both[:, :, None]).sum(axis=1) / np.maximum(n, 1)[:, None]
    return mean, n > 0


def stance_drift(foot_pos: np.ndarray, root_pos: np.ndarray, dt: float, low: float = 0.25) -> dict[str, float]:
    """How far a motion's planted feet move along its travel: what a body whose feet stick would lose.

    A foot counts as planted below ``low`` of its own height range (:func:`ampkit.eval.motion_metrics.
    contact_thresholds`) in two consecutive frames. Over the steps where any foot is planted, the planted feet's
    mean speed along the motion's net travel direction, subtracted from the root's there, is the speed a body
    would keep if its planted feet stayed put.

    Args:
        foot_pos: ``[T, F, 3]`` foot positions (m).
        root_pos: ``[T, 3]`` root positions (m).
        dt: seconds between frames.
        low: landing fraction of each foot's height range.

    Returns:
        ``root_speed`` (m/s along the travel direction, all steps), ``planted_share`` (steps with a planted
        foot), ``foot_speed`` (the planted feet's mean forward speed there) and ``implied_ratio`` (one minus
        ``foot_speed`` over the root's forward speed in those steps).
    """
    way = root_pos[-1, :2] - root_pos[0, :2]
    way = way / np.linalg.norm(way)
    vel, rows = _planted_velocity(foot_pos, dt, low)
    root_v = np.diff(root_pos[:, :2], axis=0) @ way / dt  # [T-1]
    foot = float((vel[rows] @ way).mean())
    return {"root_speed": float(root_v.mean()), "planted_share": float(rows.mean()), "foot_speed": foot,
            "implied_ratio": float(1.0 - foot / root_v[rows].mean())}  # fmt: skip


def planted_root(foot_pos: np.ndarray, dt: float, low: float = 0.25) -> np.ndarray:
    """The horizontal offsets that take the planted feet's drift out of a motion's root path.

    At each step where some foot is planted (as in :func:`stance_drift`), the planted feet's mean horizontal
    velocity is subtracted from the whole body's; the offsets accumulate from 0 at the first frame. Adding them to
    the root's and every body's horizontal position (the feet follow the root) leaves the planted feet's mean
    velocity 0 at those steps and every other step as it was.

    Args:
        foot_pos: ``[T, F, 3]`` foot positions (m).
        dt: seconds between frames.
        low: landing fraction of each foot's height range.

    Returns:
        ``[T, 2]`` offsets (m) to add to the horizontal positions of frame ``t``.
    """
    vel, _ = _planted_velocity(foot_pos, dt, low)
    return np.concatenate((np.zeros((1, 2)), np.cumsum(-vel * dt, axis=0)))
