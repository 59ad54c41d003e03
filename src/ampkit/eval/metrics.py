"""Evaluation metrics as pure functions of tensors (no networks, no environments)."""

from __future__ import annotations

import torch

from ampkit.eval.pose_metrics import accel_error, jitter, mpjpe, pa_mpjpe  # noqa: F401 (re-exported)


def gaussian_fit(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and (unbiased) covariance of samples: ``[B, D] -> ([D], [D, D])``, in float64."""
    x = x.detach().to(torch.float64).reshape(x.shape[0], -1)
    if x.shape[0] < 2:
        raise ValueError(f"gaussian_fit needs at least 2 samples, got {x.shape[0]}")
    mu = x.mean(dim=0)
    xc = x - mu
    return mu, xc.T @ xc / (x.shape[0] - 1)


def _sqrt_psd(c: torch.Tensor) -> torch.Tensor:
    """Symmetric square root of a PSD matrix by eigendecomposition (negative eigenvalues clamped)."""
    w, v = torch.linalg.eigh(0.5 * (c + c.T))
    return (v * w.clamp_min(0.0).sqrt()) @ v.T


def frechet_distance(mu1: torch.Tensor, cov1: torch.Tensor, mu2: torch.Tensor, cov2: torch.Tensor) -> torch.Tensor:
    """Squared Fréchet (2-Wasserstein) distance between two Gaussians.

    ``||mu1 - mu2||^2 + tr(C1 + C2 - 2 (C1^1/2 C2 C1^1/2)^1/2)``, which equals the FID formula
    ``tr(C1 + C2 - 2 (C1 C2)^1/2)``.

    Args:
        mu1: ``[D]`` mean of the first Gaussian.
        cov1: ``[D, D]`` its covariance.
        mu2: ``[D]`` mean of the second.
        cov2: ``[D, D]`` its covariance.

    Returns:
        ``[]`` non-negative distance (float64).
    """
    mu1, mu2, cov1, cov2 = (t.to(torch.float64) for t in (mu1, mu2, cov1, cov2))
    s1 = _sqrt_psd(cov1)
    cross = torch.linalg.eigvalsh(s1 @ cov2 @ s1).clamp_min(0.0).sqrt().sum()
    d = (mu1 - mu2).square().sum() + torch.trace(cov1) + torch.trace(cov2) - 2.0 * cross
    return d.clamp_min(0.0)


def style_distance(policy: torch.Tensor, reference: torch.Tensor, standardize: bool = True) -> float:
    """Style-fidelity distance: Fréchet distance between Gaussian fits of policy and reference features.

    With ``standardize``, both sets are first scaled per feature by the reference's mean and
    standard deviation (floored at 1e-3 times the largest), so the number has no units and
    every feature counts alike.

    Args:
        policy: ``[B_p, D]`` policy feature windows.
        reference: ``[B_r, D]`` reference feature windows.
        standardize: scale by the reference statistics first.

    Returns:
        The distance (0 for identical distributions).
    """
    p = policy.detach().to(torch.float64).reshape(policy.shape[0], -1)
    r = reference.detach().to(torch.float64).reshape(reference.shape[0], -1)
    if standardize:
        mean, std = r.mean(dim=0), r.std(dim=0)
        std = std.clamp_min(1e-3 * float(std.max().clamp_min(1e-12)))
        p, r = (p - mean) / std, (r - mean) / std
    return float(frechet_distance(*gaussian_fit(p), *gaussian_fit(r)))
