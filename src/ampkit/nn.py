"""Torch building blocks shared by the discriminators, the policy and the metrics.

An MLP, a running normaliser (its statistics live in a module's buffers, so they are saved with
it), and the one optimiser step that refuses non-finite losses and gradients.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import torch
from torch import nn


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int, activation: type[nn.Module] = nn.ReLU) -> nn.Sequential:
    """A plain MLP: Linear-activation pairs over ``hidden``, then a Linear to ``out_dim``."""
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [nn.Linear(d, h), activation()]
        d = h
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


def guarded_step(
    optimizer: torch.optim.Optimizer, loss: torch.Tensor, params: Iterable[nn.Parameter], max_grad_norm: float | None
) -> bool:
    """Backward ``loss`` and step ``optimizer``, unless the loss or the gradient norm is not finite.

    A skipped step leaves the parameters and the optimiser's moments untouched and the gradients
    cleared. With ``max_grad_norm`` the gradients are clipped to that total 2-norm first.

    Args:
        optimizer: the optimiser of ``params``.
        loss: ``[]`` the scalar to minimise.
        params: the parameters whose gradients are checked (and clipped).
        max_grad_norm: clip threshold, or None for no clipping.

    Returns:
        True if the step was taken, False if it was skipped.
    """
    optimizer.zero_grad(set_to_none=True)
    if not bool(torch.isfinite(loss)):
        return False
    loss.backward()
    params = list(params)
    if max_grad_norm is not None:
        norm = nn.utils.clip_grad_norm_(params, max_grad_norm)
    else:
        grads = [p.grad for p in params if p.grad is not None]
        norm = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads])) if grads else loss
    if not bool(torch.isfinite(norm)):
        optimizer.zero_grad(set_to_none=True)
        return False
    optimizer.step()
    return True


def all_finite(tensors: Iterable[torch.Tensor]) -> bool:
    """Whether every floating-point element of ``tensors`` is finite (integer tensors always are)."""
    return all(bool(torch.isfinite(t).all()) for t in tensors if t.is_floating_point())


class RunningNormalizer(nn.Module):
    """Per-feature running mean and variance (parallel Welford merge), applied as ``(x - mean) / std``."""

    count: torch.Tensor
    mean: torch.Tensor
    var: torch.Tensor

    def __init__(self, dim: int, eps: float = 1e-5, clip: float = 10.0) -> None:
        """Create an identity normaliser for ``dim`` features.

        Args:
            dim: number of features.
            eps: added to the variance before the square root.
            clip: normalised values are clamped to ``[-clip, clip]``.
        """
        super().__init__()
        self.eps = eps
        self.clip = clip
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Merge a batch ``x`` ``[B, dim]`` into the running statistics; rows with a NaN or inf are left out."""
        x = x.detach().reshape(-1, self.mean.shape[0]).to(torch.float64)
        x = x[torch.isfinite(x).all(dim=1)]
        n = x.shape[0]
        if n == 0:
            return
        b_mean = x.mean(dim=0)
        b_var = x.var(dim=0, unbiased=False)
        total = self.count + n
        delta = b_mean - self.mean
        new_mean = self.mean + delta * (n / total)
        m2 = self.var * self.count + b_var * n + delta.square() * (self.count * n / total)
        self.mean.copy_(new_mean)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``[..., dim]`` -> ``[..., dim]`` normalised and clamped, in ``x``'s dtype (differentiable in ``x``)."""
        mean = self.mean.to(x.dtype)
        std = torch.sqrt(self.var + self.eps).to(x.dtype)
        return torch.clamp((x - mean) / std, -self.clip, self.clip)
