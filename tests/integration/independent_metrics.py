"""Evaluation numbers written out again in numpy and scipy, to check ``ampkit``'s own against.

Nothing here calls ``ampkit``. The AMP paper's DTW pose error: quaternions (w, x, y, z) are rotated
by hand, the heading frame is the yaw of the canonical root frame's +x axis
(``root_rot * heading_offset``), and the DTW runs the textbook double loop with a walk back along a
cheapest predecessor. The style distance: features standardised by the reference, then the
Fréchet (FID) formula with scipy's matrix square root.
"""

import numpy as np
from scipy.linalg import sqrtm


def frechet_distance(policy, reference, min_std=1e-4, floor=0.0):
    """``||mu_p - mu_r||^2 + tr(C_p + C_r - 2 (C_p C_r)^1/2)`` of ``[n, D]`` windows standardised by the reference.

    Features whose reference spread is below ``min_std`` are left out; the others' spreads are raised to ``floor``.
    """
    p, r = np.asarray(policy, np.float64), np.asarray(reference, np.float64)
    mean, std = r.mean(0), r.std(0, ddof=1)
    keep = std >= min_std
    std = np.maximum(std, floor)
    p, r = (p - mean)[:, keep] / std[keep], (r - mean)[:, keep] / std[keep]
    c1, c2 = np.cov(p, rowvar=False), np.cov(r, rowvar=False)
    return float(((p.mean(0) - r.mean(0)) ** 2).sum() + np.trace(c1 + c2 - 2 * sqrtm(c1 @ c2).real))


def quat_mul(a, b):
    """``[..., 4] x [..., 4] -> [..., 4]`` Hamilton product (w, x, y, z)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    return np.stack((w, x, y, z), axis=-1)


def quat_rotate(q, v):
    """Rotate ``[..., 3]`` vectors by unit quaternions ``[..., 4]``: ``v + 2 w (u x v) + 2 u x (u x v)``."""
    w, u = q[..., :1], q[..., 1:]
    c = np.cross(u, v)
    return v + 2.0 * w * c + 2.0 * np.cross(u, c)


def heading_local(body_pos, root_pos, root_rot, heading_offset):
    """``[T, nbody, 3]`` body positions relative to the root, rotated by minus each frame's heading."""
    offset = np.broadcast_to(np.asarray(heading_offset, np.float64), (len(root_rot), 4))
    q = quat_mul(np.asarray(root_rot, np.float64), offset)
    fwd = quat_rotate(q, np.broadcast_to([1.0, 0.0, 0.0], (len(q), 3)))
    yaw = np.arctan2(fwd[:, 1], fwd[:, 0])
    rel = np.asarray(body_pos, np.float64) - np.asarray(root_pos, np.float64)[:, None]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    return np.stack((c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1], rel[..., 2]), axis=-1)


def dtw_mean_cost(cost):
    """Mean of ``cost`` along the cheapest monotone path from (0, 0) to the last cell (steps (1,0), (0,1), (1,1))."""
    n, m = cost.shape
    c = cost.tolist()
    inf = float("inf")
    acc = [[inf] * (m + 1) for _ in range(n + 1)]
    acc[0][0] = 0.0
    for i in range(1, n + 1):
        row, prev, ci = acc[i], acc[i - 1], c[i - 1]
        for j in range(1, m + 1):
            row[j] = ci[j - 1] + min(prev[j], row[j - 1], prev[j - 1])
    i, j, total, length = n, m, c[n - 1][m - 1], 1
    while (i, j) != (1, 1):
        i, j = min(((i - 1, j - 1), (i - 1, j), (i, j - 1)), key=lambda ij: acc[ij[0]][ij[1]])
        total, length = total + c[i - 1][j - 1], length + 1
    return total / length


def pose_error(pred_local, ref_local):
    """Mean over the DTW path of the mean non-root body distance; inputs ``[T, nbody, 3]`` root-relative."""
    p, r = pred_local[:, 1:], ref_local[:, 1:]
    return dtw_mean_cost(np.sqrt(((p[:, None] - r[None]) ** 2).sum(-1)).mean(-1))


def episode_pose_error(policy, reference, heading_offset):
    """:func:`pose_error` of two ``{root_pos, root_rot, body_pos}`` motions (arrays or tensors), heading frames."""

    def local(s):
        return heading_local(*(np.asarray(s[k], np.float64) for k in ("body_pos", "root_pos", "root_rot")),
                             heading_offset)  # fmt: skip

    return pose_error(local(policy), local(reference))
