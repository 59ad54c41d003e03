"""How good a retargeted clip is: key-body error, foot skate and penetration before and after clean-up, joint limits.

The foot-skate and penetration formulas are the evaluation's (:mod:`ampkit.eval.motion_metrics`), on the
contact flags the clean-up found, so the numbers compare with ``ampkit eval``'s.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ampkit.eval import motion_metrics as M
from ampkit.retarget.cleanup import foot_geometry
from ampkit.retarget.ik import body_ids, limited_hinges
from ampkit.retarget.pipeline import Retargeted, feet_of


def key_body_error(model: Any, qpos: np.ndarray, bodies: tuple[str, ...], positions: np.ndarray) -> np.ndarray:
    """``[T, K]`` distance (m) of ``bodies`` at ``qpos [T, nq]`` from ``positions [T, K, 3]``."""
    import mujoco

    ids = body_ids(model, bodies)
    d = mujoco.MjData(model)
    out = np.zeros(positions.shape[:2])
    for t, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        out[t] = np.linalg.norm(d.xpos[ids] - positions[t], axis=-1)
    return out


def limit_violations(model: Any, qpos: np.ndarray, tol: float = 1e-6) -> int:
    """Frame x hinge pairs outside the hinge's range by more than ``tol`` (rad)."""
    return sum(int(((qpos[:, adr] < lo - tol) | (qpos[:, adr] > hi + tol)).sum()) for _, adr, lo, hi in
               limited_hinges(model))  # fmt: skip


def frames_at_limit(model: Any, qpos: np.ndarray, tol: float = 1e-9) -> dict[str, int]:
    """``{hinge: frames}`` of ``qpos [T, nq]`` with the hinge within ``tol`` (rad) of either end of its range."""
    return {name: int(((qpos[:, adr] <= lo + tol) | (qpos[:, adr] >= hi - tol)).sum())
            for name, adr, lo, hi in limited_hinges(model)}  # fmt: skip


def retarget_report(r: Retargeted) -> dict[str, Any]:
    """The numbers of one retargeted clip (lengths in m, speeds in m/s).

    ``key_error_mean`` / ``key_error_max``: mapped bodies against their targets after clean-up (moved by
    the clean-up's ``ground_shift``, m, which is reported apart), the root and feet included
    (``ik_error_mean``: before clean-up); ``foot_skate_before`` / ``_after``:
    mean horizontal foot speed over steps in contact at both ends; ``penetration_before`` / ``_after``:
    mean depth of the feet below the floor, ``penetration_max_after`` the deepest; ``limit_violations``
    and ``frames_at_limit`` (per hinge) from the final trajectory.
    """
    q_after = r.cleanup.qpos if r.cleanup is not None else r.ik.qpos
    feet = body_ids(r.model, feet_of(r.clip.character))
    dt = float(np.mean(r.clip.frame_dt)) if len(r.clip.frame_dt) else 1.0 / 30.0
    contact = r.cleanup.contact if r.cleanup is not None else None
    out: dict[str, Any] = {"clip": r.clip.name, "character": r.clip.character.name, "frames": r.clip.num_frames,
                           "scale": r.scale, "ik_error_mean": float(r.ik.position_error.mean())}  # fmt: skip
    shift = r.cleanup.ground_shift if r.cleanup is not None else 0.0
    out["ground_shift"] = shift
    # after clean-up, against the targets moved by the clean-up's deliberate ground shift: that is no error
    err = key_body_error(r.model, q_after, r.targets.bodies, r.targets.positions + np.array([0.0, 0.0, shift]))
    out["key_error_mean"], out["key_error_max"] = float(err.mean()), float(err.max())
    for tag, q in (("before", r.ik.qpos), ("after", q_after)):
        pos, height = foot_geometry(r.model, q, feet)
        out[f"foot_skate_{tag}"] = M.foot_skate(pos, contact, dt) if contact is not None else float("nan")
        out[f"penetration_{tag}"] = M.penetration(height)
        out[f"penetration_max_{tag}"] = float(np.maximum(0.0, -height).max())
    out["limit_violations"] = limit_violations(r.model, q_after)
    out["frames_at_limit"] = {k: v for k, v in frames_at_limit(r.model, q_after).items() if v}
    return out
