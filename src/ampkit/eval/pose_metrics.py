"""Pose-sequence metrics on 3D joint positions, in metres.

Every function takes joint positions ``[..., T, J, 3]`` (numpy arrays, anything ``np.asarray``
accepts, or torch tensors) and returns one number in metres: a Python ``float`` for array input,
a 0-d tensor (differentiable where the formula is) for tensor input. Leading dimensions are
batch dimensions; everything is averaged over them.

- ``mpjpe``: mean per-joint position error, ``mean ||pred - gt||``.
- ``pa_mpjpe``: the same after aligning each frame of ``pred`` to ``gt`` with the optimal
  similarity transform (rotation, translation, scale), i.e. Procrustes analysis (Umeyama 1991).
- ``accel_error``: ``mean ||d2 pred - d2 gt||`` with second differences ``x[t+1] - 2 x[t] + x[t-1]``
  (metres per frame^2; multiply by fps^2 for m/s^2).
- ``jitter``: ``mean ||d3 pred||``, the jerk of the prediction alone with third differences
  (metres per frame^3; multiply by fps^3 for m/s^3).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


def _as_tensors(*xs: Any) -> tuple[list[torch.Tensor], bool]:
    """Tensors of ``xs`` (float64 for non-tensor input) and whether the input was torch."""
    is_torch = isinstance(xs[0], torch.Tensor)
    out = [x if isinstance(x, torch.Tensor) else torch.as_tensor(np.asarray(x, dtype=np.float64)) for x in xs]
    for x in out:
        if x.dim() < 3 or x.shape[-1] != 3:
            raise ValueError(f"joint positions must have shape [..., T, J, 3], got {tuple(x.shape)}")
    if len(out) == 2 and out[0].shape != out[1].shape:
        raise ValueError(f"pred and gt shapes differ: {tuple(out[0].shape)} vs {tuple(out[1].shape)}")
    return out, is_torch


def _ret(x: torch.Tensor, is_torch: bool) -> Any:
    return x if is_torch else float(x)


def _diff(x: torch.Tensor, order: int) -> torch.Tensor:
    """``[..., T - order, J, 3]`` forward differences of ``order`` along the time axis (-3)."""
    if x.shape[-3] <= order:
        raise ValueError(f"need more than {order} frames for a difference of order {order}, got {x.shape[-3]}")
    for _ in range(order):
        x = x[..., 1:, :, :] - x[..., :-1, :, :]
    return x


def mpjpe(pred: Any, gt: Any) -> Any:
    """Mean per-joint position error ``mean ||pred - gt||_2`` in metres.

    Args:
        pred: ``[..., T, J, 3]`` predicted joint positions.
        gt: ``[..., T, J, 3]`` ground-truth joint positions.

    Returns:
        The mean Euclidean distance over all leading dimensions, frames and joints.
    """
    (p, g), t = _as_tensors(pred, gt)
    return _ret((p - g).norm(dim=-1).mean(), t)


def procrustes_align(pred: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Align each frame of ``pred`` to ``gt`` with the best similarity transform.

    Solves ``min_{s, R, t} sum_j ||s R pred_j + t - gt_j||^2`` per frame with ``R`` a proper
    rotation (det +1): with centred ``P``, ``G`` ``[J, 3]`` and ``U S V^T = svd(P^T G)``,
    ``R = V diag(1, 1, d) U^T`` (``d = sign det(V U^T)``), ``s = tr(diag(1, 1, d) S) / ||P||_F^2``.

    Args:
        pred: ``[..., J, 3]`` points to move.
        gt: ``[..., J, 3]`` target points.

    Returns:
        ``[..., J, 3]`` aligned ``pred``.
    """
    mu_p = pred.mean(dim=-2, keepdim=True)
    mu_g = gt.mean(dim=-2, keepdim=True)
    p = pred - mu_p
    g = gt - mu_g
    u, s, vh = torch.linalg.svd(p.transpose(-1, -2) @ g)
    v = vh.transpose(-1, -2)
    d = torch.sign(torch.linalg.det(v @ u.transpose(-1, -2)))
    d = torch.where(d == 0, torch.ones_like(d), d)
    sign = torch.ones_like(s)
    sign[..., 2] = d
    rot = v @ (sign[..., :, None] * u.transpose(-1, -2))
    var = p.square().sum(dim=(-1, -2)).clamp_min(torch.finfo(p.dtype).tiny)
    scale = (s * sign).sum(dim=-1) / var
    return scale[..., None, None] * p @ rot.transpose(-1, -2) + mu_g


def pa_mpjpe(pred: Any, gt: Any) -> Any:
    """MPJPE after per-frame similarity Procrustes alignment (rotation, translation, scale), in metres.

    Args:
        pred: ``[..., T, J, 3]`` predicted joint positions.
        gt: ``[..., T, J, 3]`` ground-truth joint positions.

    Returns:
        ``mean ||align(pred_t, gt_t) - gt_t||`` over leading dimensions, frames and joints.
    """
    (p, g), t = _as_tensors(pred, gt)
    return _ret((procrustes_align(p, g) - g).norm(dim=-1).mean(), t)


def accel_error(pred: Any, gt: Any) -> Any:
    """Acceleration error ``mean ||d2 pred - d2 gt||`` (second differences), metres per frame^2.

    Args:
        pred: ``[..., T, J, 3]`` predicted joint positions, ``T >= 3``.
        gt: ``[..., T, J, 3]`` ground-truth joint positions.

    Returns:
        The mean over leading dimensions, the ``T - 2`` inner frames and the joints.
    """
    (p, g), t = _as_tensors(pred, gt)
    return _ret((_diff(p, 2) - _diff(g, 2)).norm(dim=-1).mean(), t)


def jitter(pred: Any) -> Any:
    """Jitter ``mean ||d3 pred||`` (third differences: jerk), metres per frame^3.

    Args:
        pred: ``[..., T, J, 3]`` joint positions, ``T >= 4``.

    Returns:
        The mean over leading dimensions, the ``T - 3`` differences and the joints.
    """
    (p,), t = _as_tensors(pred)
    return _ret(_diff(p, 3).norm(dim=-1).mean(), t)
