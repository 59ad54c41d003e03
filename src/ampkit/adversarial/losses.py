"""Adversarial losses as pure functions of discriminator logits.

Each function takes raw logits (pre-sigmoid scores ``d``) and returns a scalar tensor. The
discriminator losses are the *sum* of a mean over real samples and a mean over fake samples
(the form of the AMP and LSGAN papers); the generator losses are one mean over fake samples.
Nothing here knows about networks, optimisers or features: callers pick the loss explicitly.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F

from ampkit.errors import ConfigError


def bce_discriminator_loss(real_logits: torch.Tensor, fake_logits: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy on logits, real labelled 1 and fake labelled 0.

    ``mean(-log sigmoid(d_real)) + mean(-log(1 - sigmoid(d_fake)))``, computed stably as
    ``mean(softplus(-d_real)) + mean(softplus(d_fake))``.

    Args:
        real_logits: ``[B_r]`` or ``[B_r, 1]`` logits on reference samples.
        fake_logits: ``[B_f]`` or ``[B_f, 1]`` logits on policy samples.

    Returns:
        ``[]`` scalar loss.
    """
    return F.softplus(-real_logits).mean() + F.softplus(fake_logits).mean()


def bce_generator_loss(fake_logits: torch.Tensor) -> torch.Tensor:
    """Non-saturating generator BCE: ``mean(-log sigmoid(d_fake)) = mean(softplus(-d_fake))``.

    Args:
        fake_logits: ``[B]`` or ``[B, 1]`` logits on generated samples.

    Returns:
        ``[]`` scalar loss.
    """
    return F.softplus(-fake_logits).mean()


def lsgan_discriminator_loss(
    real_logits: torch.Tensor,
    fake_logits: torch.Tensor,
    real_target: float = 1.0,
    fake_target: float = -1.0,
) -> torch.Tensor:
    """Least-squares GAN loss: ``mean((d_real - real_target)^2) + mean((d_fake - fake_target)^2)``.

    The AMP paper uses targets +1 (real) and -1 (fake), the defaults here; VIBE uses 1 and 0.

    Args:
        real_logits: ``[B_r]`` or ``[B_r, 1]`` scores on reference samples.
        fake_logits: ``[B_f]`` or ``[B_f, 1]`` scores on policy samples.
        real_target: the score the discriminator should give real samples.
        fake_target: the score the discriminator should give fake samples.

    Returns:
        ``[]`` scalar loss.
    """
    return (real_logits - real_target).square().mean() + (fake_logits - fake_target).square().mean()


def lsgan_generator_loss(fake_logits: torch.Tensor, real_target: float = 1.0) -> torch.Tensor:
    """Least-squares generator loss: ``mean((d_fake - real_target)^2)``.

    Args:
        fake_logits: ``[B]`` or ``[B, 1]`` scores on generated samples.
        real_target: the score given to real samples, which the generator aims for.

    Returns:
        ``[]`` scalar loss.
    """
    return (fake_logits - real_target).square().mean()


def wasserstein_discriminator_loss(real_logits: torch.Tensor, fake_logits: torch.Tensor) -> torch.Tensor:
    """Wasserstein critic loss: ``mean(d_fake) - mean(d_real)`` (pair it with a gradient penalty).

    Args:
        real_logits: ``[B_r]`` or ``[B_r, 1]`` critic scores on reference samples.
        fake_logits: ``[B_f]`` or ``[B_f, 1]`` critic scores on policy samples.

    Returns:
        ``[]`` scalar loss.
    """
    return fake_logits.mean() - real_logits.mean()


def wasserstein_generator_loss(fake_logits: torch.Tensor) -> torch.Tensor:
    """Wasserstein generator loss: ``-mean(d_fake)``.

    Args:
        fake_logits: ``[B]`` or ``[B, 1]`` critic scores on generated samples.

    Returns:
        ``[]`` scalar loss.
    """
    return -fake_logits.mean()


DISC_LOSSES = ("bce", "lsgan", "lsgan_vibe", "wasserstein")
"""Names accepted by :func:`discriminator_loss_fn` and :func:`generator_loss_fn`."""

LossFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def discriminator_loss_fn(kind: str) -> LossFn:
    """The discriminator loss ``(real_logits, fake_logits) -> []`` named ``kind`` (one of :data:`DISC_LOSSES`).

    ``lsgan`` has the paper's targets +1 / -1, ``lsgan_vibe`` VIBE's 1 / 0.
    """
    if kind == "bce":
        return bce_discriminator_loss
    if kind == "lsgan":
        return lambda r, f: lsgan_discriminator_loss(r, f, real_target=1.0, fake_target=-1.0)
    if kind == "lsgan_vibe":
        return lambda r, f: lsgan_discriminator_loss(r, f, real_target=1.0, fake_target=0.0)
    if kind == "wasserstein":
        return wasserstein_discriminator_loss
    raise ConfigError(f"discriminator loss={kind!r} is unknown; use one of {DISC_LOSSES}")


def generator_loss_fn(kind: str) -> Callable[[torch.Tensor], torch.Tensor]:
    """The generator loss ``fake_logits -> []`` that pairs with discriminator loss ``kind``."""
    if kind == "bce":
        return bce_generator_loss
    if kind in ("lsgan", "lsgan_vibe"):
        return lsgan_generator_loss  # both aim generated samples at the real target, 1
    if kind == "wasserstein":
        return wasserstein_generator_loss
    raise ConfigError(f"generator loss={kind!r} is unknown; use one of {DISC_LOSSES}")
