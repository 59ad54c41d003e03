"""Discriminator regularisers as pure functions: gradient penalties, logit and weight regularisation.

The AMP gradient penalty is taken on *real* samples with respect to the *normalised* features
that the network actually sees; the caller passes those normalised inputs with
``requires_grad=True`` and the logits computed from them.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch


def _input_gradients(logits: torch.Tensor, inputs: torch.Tensor) -> torch.Tensor:
    """``[B, D]`` gradient of each sample's logit w.r.t. its input, flattened, kept in the graph."""
    if not inputs.requires_grad:
        raise ValueError("gradient penalty: inputs must require grad (call inputs.requires_grad_() before the forward)")
    (grad,) = torch.autograd.grad(logits.sum(), inputs, create_graph=True)
    return grad.reshape(grad.shape[0], -1)


def gradient_penalty(logits: torch.Tensor, inputs: torch.Tensor) -> torch.Tensor:
    """Zero-centred gradient penalty: ``mean_b ||d logit_b / d input_b||^2``.

    Because samples are independent, the gradient of ``sum(logits)`` w.r.t. ``inputs`` gives each
    sample's own gradient. The result is differentiable (``create_graph=True``).

    Args:
        logits: ``[B]`` or ``[B, 1]`` discriminator outputs computed from ``inputs``.
        inputs: ``[B, ...]`` the (normalised) network inputs, with ``requires_grad=True``.

    Returns:
        ``[]`` scalar penalty.
    """
    return _input_gradients(logits, inputs).square().sum(dim=-1).mean()


def wgan_gradient_penalty(logits: torch.Tensor, inputs: torch.Tensor, target_norm: float = 1.0) -> torch.Tensor:
    """WGAN-GP penalty: ``mean_b (||d logit_b / d input_b|| - target_norm)^2``.

    Args:
        logits: ``[B]`` or ``[B, 1]`` critic outputs computed from ``inputs`` (usually interpolates).
        inputs: ``[B, ...]`` network inputs with ``requires_grad=True``.
        target_norm: the gradient norm the critic is pushed towards (1 for 1-Lipschitz).

    Returns:
        ``[]`` scalar penalty.
    """
    norm = _input_gradients(logits, inputs).norm(dim=-1)
    return (norm - target_norm).square().mean()


def interpolate(real: torch.Tensor, fake: torch.Tensor, alpha: torch.Tensor) -> torch.Tensor:
    """Points on the segments between paired real and fake samples: ``alpha * real + (1 - alpha) * fake``.

    Args:
        real: ``[B, D]`` real samples.
        fake: ``[B, D]`` fake samples.
        alpha: ``[B]`` or ``[B, 1]`` mixing weights in [0, 1].

    Returns:
        ``[B, D]`` interpolates (detached from ``real``/``fake``; call ``requires_grad_()`` for a penalty).
    """
    a = alpha.reshape(-1, *([1] * (real.dim() - 1)))
    return (a * real + (1.0 - a) * fake).detach()


def logit_regularization(weight_matrix: torch.Tensor) -> torch.Tensor:
    """Sum of squares of the output (logit) layer's weights, ``sum(W^2)``.

    Args:
        weight_matrix: ``[1, H]`` (or any shape) weights of the final linear layer.

    Returns:
        ``[]`` scalar penalty.
    """
    return weight_matrix.square().sum()


def weight_decay_penalty(weights: Iterable[torch.Tensor]) -> torch.Tensor:
    """Sum of squares over a set of weight tensors, ``sum_i sum(W_i^2)`` (biases are usually left out).

    Args:
        weights: the tensors to penalise, e.g. every linear layer's weight matrix.

    Returns:
        ``[]`` scalar penalty (a zero tensor if ``weights`` is empty).
    """
    total: torch.Tensor | None = None
    for w in weights:
        s = w.square().sum()
        total = s if total is None else total + s
    return torch.zeros(()) if total is None else total  # (an empty set has no device to follow)
