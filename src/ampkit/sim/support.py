"""Whether a clip's motion can be carried by the floor: frames in the air that free fall cannot explain.

A body off the floor falls freely: its centre of mass accelerates at ``-g`` and its angular momentum
about the centre of mass stays as it was. A kinematic clip need not obey either (a character's masses
differ from the actor's, feet without toes float where the actor stood on them), and a physics
character started in such a frame (reference state initialisation) is given momentum it cannot keep
or undo before it lands. These functions find those frames; ``ampkit motion info`` reports them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ampkit.retarget.cleanup import runs

#: gravity (m/s^2) of the character models (:mod:`ampkit.characters.mjcf` keeps MuJoCo's default)
GRAVITY = 9.81
#: a frame is in the air when no collision geom is within this of the floor (m): the shipped walk's stance
#: feet stand up to 1.4 cm above it
GAP = 0.02


@dataclass(frozen=True)
class SupportReport:
    """What free fall says of a clip's frames in the air; times in seconds from the clip's start."""

    airborne_share: float
    """Share of the frames with no collision geom within ``gap`` of the floor."""
    pushed_share: float
    """Share of all frames that are in the air yet accelerate the centre of mass upwards faster than
    ``-g + tol`` (a push with nothing to push on)."""
    pushed_spans: list[tuple[float, float]]
    """``(first, last)`` times of each run of such frames."""
    worst_flight_momentum: float
    """Largest change of the angular momentum about the centre of mass (kg m^2/s) over one stretch in the
    air; free fall keeps it at 0."""
    worst_flight_span: tuple[float, float] | None
    """``(first, last)`` times of that stretch; None when the clip never leaves the floor."""


def body_momentum(model: Any, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whole-body centre of mass ``[T, 3]`` (m) and angular momentum about it ``[T, 3]`` (kg m^2/s), world frame.

    Args:
        model: an ``MjModel`` (the world body carries no mass, so its subtree is the character).
        qpos: ``[T, nq]`` positions.
        qvel: ``[T, nv]`` velocities.
    """
    import mujoco

    qpos, qvel = np.atleast_2d(qpos), np.atleast_2d(qvel)
    d = mujoco.MjData(model)
    com, ang = np.zeros((len(qpos), 3)), np.zeros((len(qpos), 3))
    for t in range(len(qpos)):
        d.qpos[:], d.qvel[:] = qpos[t], qvel[t]
        mujoco.mj_forward(model, d)
        mujoco.mj_subtreeVel(model, d)
        com[t], ang[t] = d.subtree_com[0], d.subtree_angmom[0]
    return com, ang


def support_report(
    lowest: np.ndarray,
    com: np.ndarray,
    ang_mom: np.ndarray,
    dt: float,
    gap: float = GAP,
    tol: float = 0.25 * GRAVITY,
) -> SupportReport:
    """Free-fall check of ``T`` frames sampled every ``dt`` s.

    Args:
        lowest: ``[T]`` distance (m) from the floor to the character's nearest collision geom.
        com: ``[T, 3]`` centre of mass (m), z up.
        ang_mom: ``[T, 3]`` angular momentum about the centre of mass (kg m^2/s).
        dt: seconds between frames.
        gap: a frame is in the air when ``lowest > gap``.
        tol: an airborne frame whose vertical acceleration (central second difference; the first and last
            frames have none) exceeds ``-g + tol`` counts as pushed.

    The angular momentum check takes each run of airborne frames of at least two frames and the largest
    ``|L[last] - L[first]|`` over them.
    """
    lowest, com, ang_mom = np.asarray(lowest), np.asarray(com), np.asarray(ang_mom)
    air = lowest > gap
    acc = np.full(len(com), -GRAVITY)
    if len(com) >= 3:
        acc[1:-1] = (com[2:, 2] - 2.0 * com[1:-1, 2] + com[:-2, 2]) / dt**2
    pushed = air & (acc > -GRAVITY + tol)
    worst, span = 0.0, None
    for a, end in runs(air):  # end exclusive
        b = end - 1
        if b > a:
            change = float(np.linalg.norm(ang_mom[b] - ang_mom[a]))
            if span is None or change > worst:
                worst, span = change, (a * dt, b * dt)
    return SupportReport(
        airborne_share=float(air.mean()),
        pushed_share=float(pushed.mean()),
        pushed_spans=[(a * dt, (end - 1) * dt) for a, end in runs(pushed)],
        worst_flight_momentum=worst,
        worst_flight_span=span,
    )
