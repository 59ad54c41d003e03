"""A Gaussian actor-critic with running observation normalisation and a state-independent log-std."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from ampkit.nn import RunningNormalizer, mlp
from ampkit.rl.config import PPOConfig


class ActorCritic(nn.Module):
    """``pi(a|s) = N(mu(s), diag(exp(log_std)^2))`` and ``V(s)``, separate MLPs on normalised observations."""

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        actor_hidden: Sequence[int] = (256, 256),
        critic_hidden: Sequence[int] = (256, 256),
        init_log_std: float = -1.0,
        learn_std: bool = True,
    ) -> None:
        """Build the actor and critic.

        Args:
            obs_dim: observation size.
            action_dim: action size.
            actor_hidden: actor MLP widths (ELU).
            critic_hidden: critic MLP widths (ELU).
            init_log_std: initial log standard deviation of every action dimension.
            learn_std: whether the log-std is trained (otherwise fixed).
        """
        super().__init__()
        self.obs_norm = RunningNormalizer(obs_dim)
        self.actor = mlp(obs_dim, actor_hidden, action_dim, nn.ELU)
        self.critic = mlp(obs_dim, critic_hidden, 1, nn.ELU)
        out = self.actor[-1]
        assert isinstance(out, nn.Linear)
        nn.init.uniform_(out.weight, -0.01, 0.01)  # near-zero initial mean action
        nn.init.zeros_(out.bias)
        self.log_std = nn.Parameter(torch.full((action_dim,), float(init_log_std)), requires_grad=learn_std)

    @classmethod
    def from_config(cls, cfg: PPOConfig, obs_dim: int, action_dim: int) -> ActorCritic:
        """The actor-critic that a PPO config describes (widths, initial log-std, learned or fixed)."""
        return cls(obs_dim, action_dim, cfg.actor_hidden, cfg.critic_hidden, cfg.init_log_std, cfg.learn_std)

    @property
    def device(self) -> torch.device:
        """Where the parameters live.

        Inputs from elsewhere are moved here, and :meth:`act` and :meth:`value` answer on the input's
        device, so a CPU simulation can drive a policy on a GPU.
        """
        return self.log_std.device

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        """The action distribution at ``[B, obs_dim]`` raw observations (normalised inside), on :attr:`device`."""
        mu = self.actor(self.obs_norm(obs.to(self.log_std.device)))
        # no argument validation: a NaN input reaches the loss, whose step is then skipped (ampkit.nn.guarded_step)
        return torch.distributions.Normal(mu, self.log_std.exp().expand_as(mu), validate_args=False)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """``[B, obs_dim]`` -> ``[B]`` state values (on ``obs``'s device)."""
        return self.critic(self.obs_norm(obs.to(self.log_std.device))).squeeze(-1).to(obs.device)

    def act(
        self, obs: torch.Tensor, deterministic: bool = False, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sample actions (from ``generator``): returns ``(actions [B, A], log_probs [B], values [B])``.

        The noise is drawn on the CPU (``generator`` is a CPU generator) whatever :attr:`device` is, so
        a seeded run draws the same actions' noise on a GPU; the results are on ``obs``'s device.
        """
        dist = self.distribution(obs)
        if deterministic:
            a = dist.mean
        else:
            noise = torch.randn(dist.mean.shape, generator=generator, dtype=dist.mean.dtype)
            a = dist.mean + dist.stddev * noise.to(dist.mean.device)
        out = obs.device
        return a.to(out), dist.log_prob(a).sum(-1).to(out), self.value(obs)

    def evaluate(self, obs: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(log_probs [B], entropy [B], values [B])`` of given actions."""
        dist = self.distribution(obs)
        return dist.log_prob(actions).sum(-1), dist.entropy().sum(-1), self.value(obs)


def gaussian_entropy(log_std: torch.Tensor) -> torch.Tensor:
    """Entropy of a diagonal Gaussian, ``sum(log_std) + 0.5 A (1 + log 2 pi)``: ``[A] -> []``."""
    return log_std.sum() + 0.5 * log_std.shape[-1] * (1.0 + math.log(2 * math.pi))
