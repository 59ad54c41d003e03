"""The discriminator: an MLP over a K-frame feature window with its own running feature normaliser."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ampkit.nn import RunningNormalizer, mlp


class Discriminator(nn.Module):
    """``D(window) -> logit``: normalise the raw features, then an MLP to one output.

    The normaliser is part of the module so its statistics are saved with it. Penalties that
    need the normalised inputs call :meth:`normalize` and :meth:`logits_from_normalized`.
    Features that never vary in the reference can be switched off (:meth:`mask_constant_features`).
    """

    feature_mask: torch.Tensor

    def __init__(self, input_dim: int, hidden: Sequence[int] = (1024, 512), init_output_scale: float = 1.0) -> None:
        """Build the network.

        Args:
            input_dim: length of a flattened K-frame feature window.
            hidden: hidden layer widths (ReLU).
            init_output_scale: uniform init range of the logit layer's weights (AMP uses 1.0).
        """
        super().__init__()
        self.normalizer = RunningNormalizer(input_dim)
        self.trunk = mlp(input_dim, hidden[:-1], hidden[-1]) if hidden else nn.Identity()
        width = hidden[-1] if hidden else input_dim
        self.act = nn.ReLU() if hidden else nn.Identity()
        self.logit = nn.Linear(width, 1)
        nn.init.uniform_(self.logit.weight, -init_output_scale, init_output_scale)
        nn.init.zeros_(self.logit.bias)
        self.register_buffer("feature_mask", torch.ones(input_dim))

    def mask_constant_features(self, reference: torch.Tensor, tol: float = 1e-4) -> int:
        """Zero every feature whose standard deviation over ``reference [B, D]`` windows is below ``tol``.

        A feature the clips never vary (the neck of ``humanoid3d_walk``: its rotation and speed are
        constant) teaches nothing about style, yet any simulated motion in it separates policy from
        reference perfectly, and the gradient penalty on real samples cannot stop that: the
        reference has no spread there for it to act on. Returns how many features were masked.
        """
        keep = reference.detach().double().std(dim=0) >= tol
        self.feature_mask.copy_(keep.to(self.feature_mask.dtype))
        return int((~keep).sum())

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """``[B, D]`` raw features -> ``[B, D]`` normalised features (masked features are 0)."""
        return self.normalizer(x) * self.feature_mask.to(x.dtype)

    def logits_from_normalized(self, z: torch.Tensor) -> torch.Tensor:
        """``[B, D]`` normalised features -> ``[B]`` logits."""
        return self.logit(self.act(self.trunk(z))).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``[B, D]`` raw features -> ``[B]`` logits."""
        return self.logits_from_normalized(self.normalize(x))

    def logit_weight(self) -> torch.Tensor:
        """``[1, H]`` weights of the output layer (for logit regularisation)."""
        return self.logit.weight

    def weights(self) -> list[torch.Tensor]:
        """Every linear layer's weight matrix, output layer included (for weight decay)."""
        return [m.weight for m in self.modules() if isinstance(m, nn.Linear)]
