"""Torch building blocks shared by the discriminators, the policy and the metrics.

An MLP, a running normaliser (its statistics live in a module's buffers, so they are saved with
it), and the one optimiser step that refuses non-finite losses and gradients. Where several
processes train together (:mod:`ampkit.train.distributed`), both take a :class:`Sync`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Protocol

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


class Sync(Protocol):
    """The collectives of processes that train one model together (one per process; see ampkit.train.distributed)."""

    world: int
    """Number of processes."""

    def sum(self, t: torch.Tensor) -> torch.Tensor:
        """``t`` summed element-wise over the processes (a new tensor; every process gets it)."""
        ...

    def mean_grads(self, params: Sequence[nn.Parameter]) -> None:
        """Replace each parameter's ``.grad`` by its mean over the processes (a missing one counts as zeros)."""
        ...


def guarded_step(
    optimizer: torch.optim.Optimizer,
    loss: torch.Tensor,
    params: Iterable[nn.Parameter],
    max_grad_norm: float | None,
    sync: Sync | None = None,
) -> bool:
    """Backward ``loss`` and step ``optimizer``, unless the loss or the gradient norm is not finite.

    A skipped step leaves the parameters and the optimiser's moments untouched and the gradients
    cleared. With ``max_grad_norm`` the gradients are clipped to that total 2-norm first. With
    ``sync`` the gradients are first averaged over the processes (a process whose loss is not
    finite contributes NaN), so that every process takes, or skips, the same step.

    Args:
        optimizer: the optimiser of ``params``.
        loss: ``[]`` the scalar to minimise.
        params: the parameters whose gradients are checked (and clipped).
        max_grad_norm: clip threshold, or None for no clipping.
        sync: the processes' collectives, or None for one process.

    Returns:
        True if the step was taken, False if it was skipped.
    """
    optimizer.zero_grad(set_to_none=True)
    params = list(params)
    finite = bool(torch.isfinite(loss))
    if sync is None:
        if not finite:
            return False
        loss.backward()
    else:
        if finite:
            loss.backward()
        else:  # still take part in the collective, so that no process waits for this one
            for p in params:
                p.grad = torch.full_like(p, float("nan"))
        sync.mean_grads(params)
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
    def update(self, x: torch.Tensor, sync: Sync | None = None) -> None:
        """Merge a batch ``x`` ``[B, dim]`` into the running statistics; rows with a NaN or inf are left out.

        With ``sync`` the batch is the union of every process's ``x``: its mean and variance come
        from sums over the processes (two passes), so all processes merge the same statistics.
        """
        x = x.detach().reshape(-1, self.mean.shape[0]).to(self.mean.device, torch.float64)
        x = x[torch.isfinite(x).all(dim=1)]
        if sync is None:
            n = x.shape[0]
            if n == 0:
                return
            b_mean = x.mean(dim=0)
            b_var = x.var(dim=0, unbiased=False)
        else:
            n_x = torch.tensor([float(x.shape[0])], dtype=torch.float64, device=x.device)
            sums = sync.sum(torch.cat((n_x, x.sum(dim=0))))
            n = int(sums[0])
            if n == 0:
                return
            b_mean = sums[1:] / n
            b_var = sync.sum((x - b_mean).square().sum(dim=0)) / n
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


def update_autocast(enabled: bool, device: torch.device) -> torch.autocast:
    """The context a learning update runs in: bfloat16 autocast on ``device`` when ``enabled``, else a no-op.

    Autocast is per thread: enter it in the thread that runs the update. Its cache of the parameters' bfloat16
    copies is off: an update takes many optimiser steps inside one context, and a cached copy would go on
    computing every step at the weights of the first (what the default cache does until the context exits).
    """
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=enabled, cache_enabled=False)
