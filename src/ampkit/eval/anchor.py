"""Re-anchoring a reference motion beside a policy, so the two stay side by side in a video.

A policy that imitates a clip drifts from it: a little slower, a few degrees of heading per
cycle. Drawn at its own world position, the reference then walks away from the policy within
seconds. Re-anchoring puts the reference's root, at chosen *anchor* frames, at the policy's
horizontal root position plus a side-by-side offset, and turns it about world z to the
policy's heading; between anchors the reference moves as in its clip, relative to that anchor.

Poses are MuJoCo ``qpos`` rows of a character whose free joint comes first: ``qpos[:, 0:3]``
is the root position and ``qpos[:, 3:7]`` the root rotation (w, x, y, z). The heading is that of
the character's facing, ``root_rot * heading_offset`` (see :class:`ampkit.characters.spec.CharacterSpec`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ampkit import rotations as R
from ampkit.errors import ConfigError

ANCHORS = ("loop", "continuous", "none")


def facing_yaw(root_rot: np.ndarray, heading_offset: Sequence[float] = (1.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    """``[T]`` heading in radians, in ``(-pi, pi]``, of the facing ``root_rot [T, 4] * heading_offset [4]``."""
    q = np.asarray(root_rot, dtype=np.float64)
    off = np.broadcast_to(np.asarray(heading_offset, dtype=np.float64), q.shape)
    return np.asarray(R.heading_angle(R.quat_mul(q, np.ascontiguousarray(off))))


def anchor_frames(anchor: str, n: int, fps: float, period: float | None = None) -> np.ndarray:
    """``[n]`` bool: the frames at which the reference is re-anchored.

    Args:
        anchor: ``loop``: frame 0 and every frame at which the reference clip, sampled at times
            ``k / fps`` from its start, has begun a new cycle of ``period`` seconds (only frame 0
            where ``period`` is None: a clip that does not loop); ``continuous``: every frame;
            ``none``: no frame.
        n: number of frames.
        fps: frames per second.
        period: the clip's cycle in seconds (loop only).
    """
    if anchor not in ANCHORS:
        raise ConfigError(f"anchor is {anchor!r}; use one of {ANCHORS}")
    if anchor == "continuous":
        return np.ones(n, dtype=bool)
    out = np.zeros(n, dtype=bool)
    if anchor == "none" or n == 0:
        return out
    if period is None:
        out[0] = True
        return out
    if not period > 0 or not fps > 0:
        raise ConfigError(f"anchor_frames: period and fps must be > 0, got {period}, {fps}")
    # The library's cycle count is floor(t / period); the slack keeps k / fps == m * period on cycle m.
    cycle = np.floor(np.arange(n) / (fps * period) + 1e-9)
    out[0] = True
    out[1:] = cycle[1:] > cycle[:-1]
    return out


def reanchor_qpos(
    reference: np.ndarray,
    policy: np.ndarray,
    anchors: np.ndarray,
    offset: np.ndarray,
    heading_offset: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
) -> np.ndarray:
    """The reference's poses, re-anchored beside the policy's at the ``anchors`` frames.

    For frame ``t`` with latest anchor ``a <= t``, with ``psi_p`` and ``psi_r`` the policy's and the
    reference's headings at ``a`` and ``Q`` the rotation about world z by ``psi_p - psi_r``:

    - root position: ``(x_p[a] + ox[a], y_p[a] + oy[a], z_r[a] + oz[a]) + Q (p_r[t] - p_r[a])``
      (the reference keeps its own height; at ``t = a`` it stands at the policy plus the offset);
    - root rotation: ``Q * q_r[t]`` (heading ``psi_p`` at ``a``, tilt and limbs untouched).

    Frames before the first anchor (all frames, where there is none) keep the reference's own
    world pose, shifted by ``offset[0]``.

    Args:
        reference: ``[T, nq]`` reference qpos (free joint first).
        policy: ``[T, >= 7]`` policy qpos; only the root, ``[:, 0:7]``, is read.
        anchors: ``[T]`` bool, the anchor frames (see :func:`anchor_frames`).
        offset: ``[T, 3]`` or ``[3]`` world-frame shift of the reference from the policy at each frame
            (e.g. along the camera's right axis); only its values at anchor frames (and frame 0) are used.
        heading_offset: ``[4]`` the character's facing in its root frame (``root_rot * heading_offset``).

    Returns:
        ``[T, nq]`` a new array: the reference with root position and rotation replaced.
    """
    ref = np.asarray(reference, dtype=np.float64)
    pol = np.asarray(policy, dtype=np.float64)
    anchors = np.asarray(anchors, dtype=bool)
    n = ref.shape[0]
    if ref.ndim != 2 or ref.shape[1] < 7 or pol.ndim != 2 or pol.shape[0] != n or pol.shape[1] < 7:
        raise ConfigError(f"reanchor_qpos: need reference [T, nq >= 7], policy [T, >= 7]; got {ref.shape}, {pol.shape}")
    if anchors.shape != (n,):
        raise ConfigError(f"reanchor_qpos: anchors must be [{n}] bool, got {anchors.shape}")
    off = np.broadcast_to(np.asarray(offset, dtype=np.float64), (n, 3))
    out = ref.copy()
    a = np.maximum.accumulate(np.where(anchors, np.arange(n), -1))  # [T] latest anchor, -1 before the first
    free = a < 0
    out[free, 0:3] = ref[free, 0:3] + off[0]
    t = np.nonzero(~free)[0]
    if len(t) == 0:
        return out
    a = a[t]
    psi_p = facing_yaw(pol[a, 3:7], heading_offset)
    delta = psi_p - facing_yaw(ref[a, 3:7], heading_offset)
    c, s = np.cos(delta), np.sin(delta)
    d = ref[t, 0:3] - ref[a, 0:3]
    base = np.concatenate([pol[a, 0:2], ref[a, 2:3]], axis=1) + off[a]
    out[t, 0] = base[:, 0] + c * d[:, 0] - s * d[:, 1]
    out[t, 1] = base[:, 1] + s * d[:, 0] + c * d[:, 1]
    out[t, 2] = base[:, 2] + d[:, 2]
    z = np.zeros_like(delta)
    q = np.stack([np.cos(delta / 2), z, z, np.sin(delta / 2)], axis=1)
    out[t, 3:7] = R.quat_normalize(R.quat_mul(q, np.ascontiguousarray(ref[t, 3:7])))
    return out
