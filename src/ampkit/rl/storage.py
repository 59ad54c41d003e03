"""Fixed-size rollout storage: ``T`` steps of ``N`` environments, filled step by step."""

from __future__ import annotations

from collections.abc import Iterator

import torch


class RolloutStorage:
    """Preallocated ``[T, N, ...]`` tensors for one PPO iteration, plus the AMP features of each transition."""

    def __init__(self, num_steps: int, num_envs: int, obs_dim: int, action_dim: int, amp_dim: int) -> None:
        """Allocate storage for ``num_steps`` x ``num_envs`` transitions."""
        t, n = num_steps, num_envs
        self.num_steps, self.num_envs = t, n
        self.obs = torch.zeros(t, n, obs_dim)
        self.actions = torch.zeros(t, n, action_dim)
        self.log_probs = torch.zeros(t, n)
        self.values = torch.zeros(t, n)
        self.next_values = torch.zeros(t, n)
        self.task_rewards = torch.zeros(t, n)
        self.rewards = torch.zeros(t, n)
        self.terminated = torch.zeros(t, n, dtype=torch.bool)
        self.dones = torch.zeros(t, n, dtype=torch.bool)
        self.amp_obs = torch.zeros(t, n, amp_dim)
        self.advantages = torch.zeros(t, n)
        self.returns = torch.zeros(t, n)
        self.step = 0

    def add(self, **tensors: torch.Tensor) -> None:
        """Write one step; keys are the field names (``obs``, ``actions``, ..., ``amp_obs``)."""
        if self.step >= self.num_steps:
            raise IndexError("rollout storage is full; call clear() first")
        for name, value in tensors.items():
            getattr(self, name)[self.step].copy_(value.detach())
        self.step += 1

    def clear(self) -> None:
        """Start a new rollout."""
        self.step = 0

    def minibatches(
        self, num_minibatches: int, generator: torch.Generator | None = None
    ) -> Iterator[dict[str, torch.Tensor]]:
        """Shuffled flat minibatches of ``obs, actions, log_probs, values, advantages, returns``."""
        total = self.num_steps * self.num_envs
        perm = torch.randperm(total, generator=generator)
        flat = {
            k: getattr(self, k).reshape(total, *getattr(self, k).shape[2:])
            for k in ("obs", "actions", "log_probs", "values", "advantages", "returns")
        }
        size = total // num_minibatches
        for i in range(num_minibatches):
            idx = perm[i * size : (i + 1) * size]
            yield {k: v[idx] for k, v in flat.items()}
