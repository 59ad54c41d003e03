"""``AMPLoss``: an adversarial motion prior as a loss that any sequence-model training loop can use.

The prior (a discriminator over ``[B, T, J, D]`` joint features, :mod:`ampkit.structured.priors`)
gives ``K`` logits per sequence: ``K = 1`` for a holistic prior, ``K = J`` for per-joint priors.
The adversarial terms are the functions of :mod:`ampkit.adversarial.losses` applied to each of the
K logit columns (``torch.func.vmap`` over the column axis) and combined with per-joint weights
normalised to sum to one, so a per-joint loss is on the same scale as a holistic one:

- discriminator: ``sum_k w_k L_D(d_real[:, k], d_fake[:, k]) + gp_weight * sum_k w_k GP_k``, where
  ``GP_k`` is :func:`ampkit.adversarial.penalties.gradient_penalty` of logit ``k`` on *real* sequences
  taken w.r.t. the *normalised* features the prior actually reads: each logit's penalty weighted as its
  loss, so a per-joint prior is regularised as strongly as a holistic one. Per-joint logits read
  disjoint inputs, so one pass gives it: ``||grad sum_k sqrt(w_k) d_k||^2 = sum_k w_k ||grad d_k||^2``
  (until 2026-12-25 the gradient of ``sum_k w_k d_k``, i.e. ``sum_k w_k^2 GP_k``: 1/J of the strength
  with uniform weights);
- generator: ``sum_k w_k L_G(d_fake[:, k])``.

**Feature regulariser** (:meth:`AMPLoss.feature_loss`):
``feature_weight * mean_{b, t, c} (f_theta(x)_{btc} - f_sup(x)_{btc})^2``, a mean squared
difference between the estimator's intermediate features ``f_theta`` and those of a *frozen copy
of the same estimator trained with the supervised losses alone* ``f_sup``, on the same input.
Why this form: the adversarial gradient only says "move the output towards plausible motion";
left alone, the estimator can satisfy it by changing what its features encode (dropping input
evidence for a plausible average pose), which raises PA-MPJPE. Anchoring the features to the
supervised solution keeps the per-frame evidence the supervised objective found, and leaves
the layers after them free to change the motion's dynamics. The mean (not the sum) over the
feature width keeps the weight independent of the layer size; the squared L2 form is smooth at
zero, so the regulariser vanishes with its gradient when nothing moved.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from torch import nn

from ampkit.adversarial.losses import discriminator_loss_fn, generator_loss_fn
from ampkit.adversarial.penalties import gradient_penalty
from ampkit.errors import ConfigError
from ampkit.structured.priors import sequence_features


@dataclass(frozen=True)
class AMPLossConfig:
    """Settings of :class:`AMPLoss`."""

    loss: str = "lsgan"
    """``"lsgan"`` (targets +1 real, -1 fake) or ``"bce"`` (non-saturating generator loss)."""
    gp_weight: float = 0.0
    """Weight of the gradient penalty on real sequences (0 turns it off)."""
    feature_weight: float = 0.0
    """Weight of the feature regulariser returned by ``feature_loss`` (0 turns it off)."""
    parent_context: bool = True
    """Give each joint its offset from its parent as extra features (needs ``parents``)."""

    def __post_init__(self) -> None:
        if self.loss not in ("lsgan", "bce"):
            raise ConfigError(f"AMPLossConfig.loss must be 'lsgan' or 'bce', got {self.loss!r}")
        if self.gp_weight < 0:
            raise ConfigError(f"AMPLossConfig.gp_weight must be >= 0, got {self.gp_weight}")
        if self.feature_weight < 0:
            raise ConfigError(f"AMPLossConfig.feature_weight must be >= 0, got {self.feature_weight}")


class AMPLoss(nn.Module):
    """Adversarial prior loss on joint-position sequences ``[B, T, J, 3]``."""

    feat_mean: torch.Tensor
    feat_std: torch.Tensor
    joint_weights: torch.Tensor

    def __init__(
        self,
        prior: nn.Module,
        num_joints: int,
        config: AMPLossConfig | None = None,
        parents: Sequence[int] | None = None,
        joint_weights: Sequence[float] | torch.Tensor | None = None,
    ) -> None:
        """Wrap a prior.

        Args:
            prior: maps normalised features ``[B, T, J, D]`` to logits ``[B, K]`` (K = 1 or J).
            num_joints: J.
            config: loss settings (default :class:`AMPLossConfig`).
            parents: J parent indices for the parent-context features (``-1``: the origin).
            joint_weights: K non-negative weights of the logit columns (default all equal).
        """
        super().__init__()
        self.config = config or AMPLossConfig()
        if self.config.parent_context and parents is None:
            raise ConfigError("AMPLossConfig.parent_context needs parents; pass parents=... or parent_context=False")
        self.prior = prior
        self.num_joints = num_joints
        self.parents = tuple(parents) if (parents is not None and self.config.parent_context) else None
        feat_dim = 12 if self.parents is not None else 9
        self.feat_dim = feat_dim
        self.register_buffer("feat_mean", torch.zeros(num_joints, feat_dim))
        self.register_buffer("feat_std", torch.ones(num_joints, feat_dim))
        w = None if joint_weights is None else torch.as_tensor(joint_weights, dtype=torch.float32)
        if w is not None and ((w < 0).any() or w.sum() <= 0 or w.dim() != 1):
            raise ConfigError(f"joint_weights must be a 1-D list of non-negative numbers with a positive sum, got {w}")
        self.uniform = w is None  # weights 1/K for the K logits the prior gives
        self.register_buffer("joint_weights", torch.ones(1) if w is None else w / w.sum())
        self._d_fn: Callable[..., torch.Tensor] = discriminator_loss_fn(self.config.loss)  # the AMP losses' own
        self._g_fn: Callable[..., torch.Tensor] = generator_loss_fn(self.config.loss)

    @torch.no_grad()
    def fit_normaliser(self, real_seq: torch.Tensor) -> None:
        """Set the feature mean and std per joint and channel from real sequences ``[N, T, J, 3]``."""
        f = sequence_features(real_seq, self.parents).reshape(-1, self.num_joints, self.feat_dim)
        if f.shape[0] < 2:
            raise ConfigError(f"fit_normaliser: {f.shape[0]} frame(s) of real motion; a std needs at least 2")
        self.feat_mean.copy_(f.mean(dim=0))
        self.feat_std.copy_(f.std(dim=0).clamp_min(1e-3))

    def features(self, seq: torch.Tensor) -> torch.Tensor:
        """``[B, T, J, 3]`` positions -> ``[B, T, J, D]`` normalised prior features."""
        return (sequence_features(seq, self.parents) - self.feat_mean) / self.feat_std

    def _weights(self, k: int) -> torch.Tensor:
        w = self.joint_weights
        if self.uniform:
            return torch.full((k,), 1.0 / k, device=w.device, dtype=w.dtype)
        if w.numel() != k:
            raise ConfigError(f"joint_weights has {w.numel()} entries but the prior gives {k} logits per sequence")
        return w

    def logits(self, seq: torch.Tensor) -> torch.Tensor:
        """``[B, T, J, 3]`` -> ``[B, K]`` prior logits."""
        return self.prior(self.features(seq))  # type: ignore[no-any-return]

    def discriminator_loss(
        self, real_seq: torch.Tensor, fake_seq: torch.Tensor, penalty_scale: float = 1.0
    ) -> torch.Tensor:
        """Loss of the prior: real sequences ``[B_r, T, J, 3]`` vs generated ``[B_f, T, J, 3]`` (detached).

        Args:
            real_seq: ``[B_r, T, J, 3]`` reference motion.
            fake_seq: ``[B_f, T, J, 3]`` the sequence model's output (gradients are not taken through it).
            penalty_scale: multiplies ``gp_weight`` for this call; 0 skips the penalty. A loop that
                takes the (costly, double-backward) penalty only every k-th step passes k there
                and 0 elsewhere ("lazy" regularisation, StyleGAN2).

        Returns:
            ``[]`` weighted adversarial loss plus ``gp_weight * penalty_scale`` times the gradient penalty on real.
        """
        gp_w = self.config.gp_weight * penalty_scale
        real_f = self.features(real_seq).detach()
        if gp_w > 0:
            real_f.requires_grad_(True)
        d_real = self.prior(real_f)
        d_fake = self.prior(self.features(fake_seq.detach()))
        w = self._weights(d_real.shape[1])
        per_col = torch.func.vmap(self._d_fn, in_dims=(1, 1))(d_real, d_fake)
        loss = (w * per_col).sum()
        if gp_w > 0:
            loss = loss + gp_w * gradient_penalty(d_real @ w.sqrt(), real_f)  # sum_k w_k GP_k (module docstring)
        return loss

    def generator_loss(self, fake_seq: torch.Tensor) -> torch.Tensor:
        """Loss of the sequence model: make ``fake_seq [B, T, J, 3]`` look real to the prior (``[]``)."""
        d_fake = self.logits(fake_seq)
        w = self._weights(d_fake.shape[1])
        return (w * torch.func.vmap(self._g_fn, in_dims=1)(d_fake)).sum()

    def feature_loss(self, features: torch.Tensor, reference_features: torch.Tensor) -> torch.Tensor:
        """Feature regulariser ``feature_weight * mean((features - reference_features)^2)`` (module docstring).

        Args:
            features: ``[B, T, C]`` (any shape) intermediate features of the trained estimator.
            reference_features: same shape, from the frozen supervised-only estimator on the same input.

        Returns:
            ``[]`` weighted penalty (gradient flows into ``features`` only).
        """
        return self.config.feature_weight * (features - reference_features.detach()).square().mean()
