"""Style rewards from discriminator logits, and the task/style reward combination, as pure kernels."""

from __future__ import annotations

from typing import Literal

import torch

from ampkit.errors import ConfigError

StyleRewardKind = Literal["lsgan", "gail", "log_d"]
STYLE_REWARD_KINDS: tuple[str, ...] = ("lsgan", "gail", "log_d")


def lsgan_style_reward(logits: torch.Tensor) -> torch.Tensor:
    """``max(0, 1 - 0.25 (d - 1)^2)``: 1 at ``d = +1`` (real target), 0 at ``d <= -1`` (fake target).

    Args:
        logits: ``[...]`` discriminator scores.

    Returns:
        ``[...]`` rewards in [0, 1].
    """
    return torch.clamp(1.0 - 0.25 * (logits - 1.0).square(), min=0.0)


def gail_style_reward(logits: torch.Tensor) -> torch.Tensor:
    """``-log(max(1 - sigmoid(d), 1e-4))``: non-negative, grows as the sample looks more real.

    Args:
        logits: ``[...]`` discriminator logits.

    Returns:
        ``[...]`` rewards in [0, -log(1e-4)].
    """
    return -torch.log(torch.clamp(1.0 - torch.sigmoid(logits), min=1e-4))


def log_d_style_reward(logits: torch.Tensor) -> torch.Tensor:
    """``log(max(sigmoid(d), 1e-4))``: non-positive, 0 for a sample judged certainly real.

    Args:
        logits: ``[...]`` discriminator logits.

    Returns:
        ``[...]`` rewards in [log(1e-4), 0].
    """
    return torch.log(torch.clamp(torch.sigmoid(logits), min=1e-4))


_KERNELS = {"lsgan": lsgan_style_reward, "gail": gail_style_reward, "log_d": log_d_style_reward}


def style_reward(logits: torch.Tensor, kind: str = "lsgan", scale: float = 1.0) -> torch.Tensor:
    """The style reward of ``kind`` at ``logits``, times ``scale``.

    Args:
        logits: ``[B]`` or ``[B, 1]`` discriminator outputs on policy transitions.
        kind: ``"lsgan"`` (``max(0, 1 - 0.25 (d - 1)^2)``), ``"gail"`` (``-log(max(1 - sigmoid(d), 1e-4))``)
            or ``"log_d"`` (``log(max(sigmoid(d), 1e-4))``).
        scale: multiplier applied to the reward.

    Returns:
        Rewards with the shape of ``logits``.

    Raises:
        ConfigError: ``kind`` is not one of the three.
    """
    if kind not in _KERNELS:
        raise ConfigError(f"style_reward kind={kind!r} is unknown; use one of {STYLE_REWARD_KINDS}")
    return scale * _KERNELS[kind](logits)


def combine_rewards(task: torch.Tensor, style: torch.Tensor, w_task: float, w_style: float) -> torch.Tensor:
    """``w_task * task + w_style * style``.

    Args:
        task: ``[...]`` task rewards.
        style: ``[...]`` style rewards, same shape.
        w_task: task weight.
        w_style: style weight.

    Returns:
        ``[...]`` combined rewards.
    """
    return w_task * task + w_style * style
