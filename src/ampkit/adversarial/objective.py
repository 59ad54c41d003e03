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
    sees (for ``wasserstein``, the WGAN-GP penalty on normalised real/fake interpolates).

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
        ``([] loss, stats)`` with stats ``loss``, ``gp``, ``real_logit``, ``fake_logit``,
        ``acc_real`` and ``acc_fake`` (fraction classified correctly; threshold 0 on the logit).
    """
    loss_fn = discriminator_loss_fn(loss)
    z_real = disc.normalize(real).detach().requires_grad_(True)
    z_fake = disc.normalize(fake).detach()
    d_real = disc.logits_from_normalized(z_real)
    d_fake = disc.logits_from_normalized(z_fake)
    main = loss_fn(d_real, d_fake)
    if loss == "wasserstein":
        n = min(z_real.shape[0], z_fake.shape[0])
        alpha = torch.rand(n, generator=generator, dtype=z_real.dtype).to(z_real.device)  # drawn on the CPU
        z_mix = interpolate(z_real[:n], z_fake[:n], alpha).requires_grad_(True)
        gp = wgan_gradient_penalty(disc.logits_from_normalized(z_mix), z_mix)
    else:
        gp = gradient_penalty(d_real, z_real)
    total = main + grad_penalty * gp
    if logit_reg > 0:
        total = total + logit_reg * logit_regularization(disc.logit_weight())
    if weight_decay > 0:
        total = total + weight_decay * weight_decay_penalty(disc.weights())
    stats = {
        "disc/loss": float(main.detach()),
        "disc/grad_penalty": float(gp.detach()),
        "disc/real_logit": float(d_real.detach().mean()),
        "disc/fake_logit": float(d_fake.detach().mean()),
        "disc/acc_real": float((d_real.detach() > 0).float().mean()),
        "disc/acc_fake": float((d_fake.detach() < 0).float().mean()),
    }
    return total, stats
