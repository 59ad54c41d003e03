"""Safety reward terms for legged robots, as pure kernels (each returns a penalty ``>= 0``).

The terms follow the AMP-on-hardware literature (Alvarez et al. 2025; Vollenweider et al.
2022): joint torque, action rate, foot impact, stumbling and foot clearance. Each kernel maps
batched tensors to ``[N]`` penalties; :func:`safety_reward` weights and sums them into a
reward (negative), so a weight of 0 removes a term.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch

from ampkit.errors import ConfigError


def torque_penalty(torques: torch.Tensor) -> torch.Tensor:
    """Sum of squared joint torques. ``[N, A] -> [N]`` (N m)^2."""
    return torques.square().sum(-1)


def action_rate_penalty(actions: torch.Tensor, prev_actions: torch.Tensor) -> torch.Tensor:
    """Sum of squared action changes between control steps. ``[N, A], [N, A] -> [N]``."""
    return (actions - prev_actions).square().sum(-1)


def foot_impact_penalty(contact_force: torch.Tensor, prev_contact_force: torch.Tensor) -> torch.Tensor:
    """Sum over feet of the rise in normal contact force since the last step (landing impacts).

    Args:
        contact_force: ``[N, F]`` normal force on each foot now (N).
        prev_contact_force: ``[N, F]`` the same one control step earlier.

    Returns:
        ``[N]`` newtons; only increases count, so standing still costs nothing.
    """
    return (contact_force - prev_contact_force).clamp(min=0.0).sum(-1)


def stumble_penalty(foot_force: torch.Tensor, ratio: float = 2.0) -> torch.Tensor:
    """Number of feet whose horizontal contact force exceeds ``ratio`` times the vertical one.

    Args:
        foot_force: ``[N, F, 3]`` world-frame contact force on each foot (N).
        ratio: horizontal/vertical force ratio above which a foot is stumbling (hits a wall).

    Returns:
        ``[N]`` count of stumbling feet.
    """
    horizontal = foot_force[..., :2].norm(dim=-1)
    return (horizontal > ratio * foot_force[..., 2].abs()).to(foot_force.dtype).sum(-1)


def foot_clearance_penalty(foot_height: torch.Tensor, foot_speed: torch.Tensor, target_height: float) -> torch.Tensor:
    """Squared shortfall of swing-foot height, weighted by the foot's horizontal speed.

    Args:
        foot_height: ``[N, F]`` height of each foot above the ground (m).
        foot_speed: ``[N, F]`` horizontal speed of each foot (m/s); a foot in stance (speed 0)
            costs nothing, a fast swing foot that drags along the ground costs most.
        target_height: wanted swing height (m).

    Returns:
        ``[N]`` in ``m^2 * m/s``.
    """
    return ((target_height - foot_height).clamp(min=0.0).square() * foot_speed).sum(-1)


@dataclass(frozen=True)
class SafetyRewardConfig:
    """Weights of the safety terms (each multiplies a penalty; the sum is subtracted)."""

    torque: float = 0.0
    """Weight of the squared joint torques, per (N m)^2 (typical 1e-5)."""
    action_rate: float = 0.0
    """Weight of the squared action change per step (typical 0.01)."""
    foot_impact: float = 0.0
    """Weight of the rise in foot contact force, per N (typical 1e-3)."""
    stumble: float = 0.0
    """Weight per stumbling foot (typical 0.5)."""
    foot_clearance: float = 0.0
    """Weight of the swing-foot clearance shortfall (typical 1.0)."""
    clearance_height: float = 0.08
    """Target swing-foot height for the clearance term (m)."""
    stumble_ratio: float = 2.0
    """Horizontal/vertical contact-force ratio that counts as a stumble."""

    def __post_init__(self) -> None:
        for f in fields(self):
            if getattr(self, f.name) < 0:
                raise ConfigError(f"SafetyRewardConfig.{f.name} = {getattr(self, f.name)}: weights must be >= 0")


def safety_reward(
    terms: dict[str, torch.Tensor], cfg: SafetyRewardConfig
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Weighted sum of penalty terms, as a (non-positive) reward.

    Args:
        terms: ``{"torque": [N], "action_rate": [N], ...}`` penalties from the kernels above;
            a term with weight 0 may be left out.
        cfg: the weights.

    Returns:
        ``(reward [N] = -sum_k w_k * term_k, {name: weighted term [N]})``.
    """
    weighted: dict[str, torch.Tensor] = {}
    for name in ("torque", "action_rate", "foot_impact", "stumble", "foot_clearance"):
        w = getattr(cfg, name)
        if w == 0.0:
            continue
        if name not in terms:
            raise ConfigError(f"safety weight {name} = {w} but the environment gave no {name!r} term; set it to 0")
        weighted[name] = w * terms[name]
    if not weighted:
        any_term = next(iter(terms.values()), torch.zeros(1))
        return torch.zeros_like(any_term), weighted
    return -torch.stack(list(weighted.values())).sum(0), weighted
