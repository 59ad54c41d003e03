"""Generalised advantage estimation with terminations and time-outs kept apart."""

from __future__ import annotations

import torch


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    next_values: torch.Tensor,
    terminated: torch.Tensor,
    dones: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and value targets over a rollout of ``T`` steps of ``N`` environments.

    ``next_values[t]`` is ``V`` of the state reached by step ``t`` *before* any reset (the
    terminal observation for an episode that ended). A termination (fall, failure) cuts the
    bootstrap; a time-out does not, so the truncated episode is bootstrapped from
    ``next_values``. Either one stops the advantage from flowing back across the episode boundary::

        delta_t = r_t + gamma * (1 - terminated_t) * next_values_t - values_t
        A_t     = delta_t + gamma * lam * (1 - dones_t) * A_{t+1}

    Args:
        rewards: ``[T, N]`` rewards.
        values: ``[T, N]`` ``V(s_t)``.
        next_values: ``[T, N]`` ``V(s'_t)``, the successor state before reset.
        terminated: ``[T, N]`` bool, the episode ended in a terminal state (no bootstrap).
        dones: ``[T, N]`` bool, the episode ended for any reason (termination or time-out).
        gamma: discount.
        lam: GAE lambda.

    Returns:
        ``(advantages [T, N], returns [T, N])`` with ``returns = advantages + values``.
    """
    not_term = 1.0 - terminated.to(rewards.dtype)
    not_done = 1.0 - dones.to(rewards.dtype)
    deltas = rewards + gamma * not_term * next_values - values
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        last = deltas[t] + gamma * lam * not_done[t] * last
        adv[t] = last
    return adv, adv + values
