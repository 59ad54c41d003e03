"""The discriminator's training objective: the chosen loss plus its separately weighted regularisers."""

from __future__ import annotations

import torch

from ampkit.adversarial.losses import discriminator_loss_fn
from ampkit.adversarial.networks import Discriminator
from ampkit.adversarial.penalties import (
    gradient_penalty,
    interpolate,
    logit_regularization,
    weight_decay_penalty,
    wgan_gradient_penalty,
)


def discriminator_objective(
    disc: Discriminator,
    real: torch.Tensor,
    fake: torch.Tensor,
    loss: str = "bce",
    grad_penalty: float = 5.0,
    logit_reg: float = 0.05,
    weight_decay: float = 1e-4,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Total discriminator loss on a batch, and its parts for logging.

    The gradient penalty is taken on *real* samples w.r.t. the *normalised* features the MLP
    sees (for ``wasserstein``, the WGAN-GP penalty on normalised real/fake interpolates), and only
    along the features that are switched on (:meth:`Discriminator.mask_constant_features`): a
    masked input is always 0, so the logit's slope along it can never matter. (Until 2026-12-25 the
    penalty also counted those slopes, which the first layer's random weights on a masked input make
    non-zero: with the humanoid's masked neck, a share of the penalty that no input could change.)

    Args:
        disc: the discriminator (its normaliser is not updated here).
        real: ``[B_r, D]`` raw reference feature windows.
        fake: ``[B_f, D]`` raw policy feature windows.
        loss: one of ``bce``, ``lsgan`` (+1/-1), ``lsgan_vibe`` (1/0), ``wasserstein``.
        grad_penalty: weight of the gradient penalty.
        logit_reg: weight of the logit-layer weight penalty.
        weight_decay: weight of the all-weights penalty.
        generator: random source for WGAN-GP interpolation.

    Returns:
        ``([] loss, stats)`` with stats ``disc/loss`` (the loss without penalties), ``disc/grad_penalty``,
        ``disc/real_logit``, ``disc/fake_logit``, ``disc/acc_real`` and ``disc/acc_fake`` (fraction classified
        correctly: on the real side of the midpoint of the loss's targets, 0.5 for ``lsgan_vibe``'s 1/0 and 0
        otherwise; the midpoint itself counts as neither).
    """
    loss_fn = discriminator_loss_fn(loss)
    mask = disc.feature_mask.to(real.dtype)
    # the penalties differentiate w.r.t. the normalised features before the mask: a masked one gets slope 0
    n_real = disc.normalizer(real).detach().requires_grad_(True)
    n_fake = disc.normalizer(fake).detach()
    d_real = disc.logits_from_normalized(n_real * mask)
    d_fake = disc.logits_from_normalized(n_fake * mask)
    main = loss_fn(d_real, d_fake)
    if loss == "wasserstein":
        n = min(n_real.shape[0], n_fake.shape[0])
        alpha = torch.rand(n, generator=generator, dtype=n_real.dtype).to(n_real.device)  # drawn on the CPU
        n_mix = interpolate(n_real[:n].detach(), n_fake[:n], alpha).requires_grad_(True)
        gp = wgan_gradient_penalty(disc.logits_from_normalized(n_mix * mask), n_mix)
    else:
        gp = gradient_penalty(d_real, n_real)
    total = main + grad_penalty * gp
    if logit_reg > 0:
        total = total + logit_reg * logit_regularization(disc.logit_weight())
    if weight_decay > 0:
        total = total + weight_decay * weight_decay_penalty(disc.weights())
    mid = 0.5 if loss == "lsgan_vibe" else 0.0  # between the real and fake targets (bce, wasserstein: logit 0)
    stats = {
        "disc/loss": float(main.detach()),
        "disc/grad_penalty": float(gp.detach()),
        "disc/real_logit": float(d_real.detach().mean()),
        "disc/fake_logit": float(d_fake.detach().mean()),
        "disc/acc_real": float((d_real.detach() > mid).float().mean()),
        "disc/acc_fake": float((d_fake.detach() < mid).float().mean()),
    }
    return total, stats
