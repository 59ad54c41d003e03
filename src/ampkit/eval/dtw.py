"""Dynamic time warping and the AMP paper's pose error.

Peng et al. (2021) measure imitation by the mean, over joints, of the distance between the
root-relative joint positions of the character and of the reference, after aligning the two
sequences in time with dynamic time warping (DTW). The policy is not phase-locked to the
clip, so a frame-by-frame comparison would punish a slightly slower gait as a wrong one.
"""

from __future__ import annotations

import numpy as np


def dtw(cost: np.ndarray) -> tuple[float, list[tuple[int, int]]]:
    """Optimal monotone alignment under a frame-to-frame cost matrix.

    Steps are (1, 0), (0, 1) and (1, 1); the path runs from ``(0, 0)`` to ``(T1-1, T2-1)``.
    The recursion is evaluated one anti-diagonal at a time, so the Python loop runs
    ``T1 + T2 - 1`` times, not ``T1 * T2``.

    Args:
        cost: ``[T1, T2]`` non-negative costs.

    Returns:
        ``(total cost along the path, path as a list of (i, j))``.
    """
    cost = np.asarray(cost, dtype=np.float64)
    if cost.ndim != 2 or min(cost.shape) == 0:
        raise ValueError(f"cost must be a non-empty [T1, T2] matrix, got shape {cost.shape}")
    n, m = cost.shape
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for d in range(n + m - 1):
        i = np.arange(max(0, d - m + 1), min(n, d + 1))
        j = d - i
        best = np.minimum(np.minimum(acc[i, j + 1], acc[i + 1, j]), acc[i, j])
        acc[i + 1, j + 1] = cost[i, j] + best
    path = [(n - 1, m - 1)]
    i, j = n, m
    while (i, j) != (1, 1):
        moves = ((i - 1, j - 1), (i - 1, j), (i, j - 1))
        i, j = min(moves, key=lambda ij: acc[ij])
        path.append((i - 1, j - 1))
    return float(acc[n, m]), path[::-1]


def pose_error_dtw(pred: np.ndarray, ref: np.ndarray) -> float:
    """The AMP paper's pose error: mean joint distance of root-relative positions after DTW.

    Args:
        pred: ``[T1, J, 3]`` joint (body) positions of the character, metres, with the root
            at index 0 (positions are made root-relative here).
        ref: ``[T2, J, 3]`` the reference's positions, same joints.

    Returns:
        Metres: the mean over the aligned frame pairs of the mean over the non-root joints
        of ``|(x_j - x_root) - (y_j - y_root)|``.
    """
    pred = np.asarray(pred, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    if pred.ndim != 3 or pred.shape[1:] != ref.shape[1:] or pred.shape[-1] != 3:
        raise ValueError(f"pred and ref must be [T, J, 3] with the same J, got {pred.shape} and {ref.shape}")
    p = pred[:, 1:] - pred[:, :1]  # the root itself is always 0 relative to the root: left out
    r = ref[:, 1:] - ref[:, :1]
    cost = np.linalg.norm(p[:, None] - r[None], axis=-1).mean(-1)  # [T1, T2]
    _, path = dtw(cost)
    ii, jj = np.array(path).T
    return float(cost[ii, jj].mean())
