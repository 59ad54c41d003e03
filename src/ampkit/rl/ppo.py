"""PPO: the clipped surrogate loss as a pure function, and the epoch / minibatch update."""

from __future__ import annotations

import torch
from torch import nn

from ampkit.nn import Sync, guarded_step
from ampkit.rl.config import PPOConfig
from ampkit.rl.storage import RolloutStorage


def ppo_loss(
    log_probs: torch.Tensor,
    old_log_probs: torch.Tensor,
    advantages: torch.Tensor,
    values: torch.Tensor,
    old_values: torch.Tensor,
    returns: torch.Tensor,
    entropy: torch.Tensor,
    clip: float = 0.2,
    value_clip: float | None = 0.2,
    value_coef: float = 1.0,
    entropy_coef: float = 0.0,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The PPO objective to minimise, and its parts.

    ``ratio = exp(logp - old_logp)``; policy loss ``-mean(min(ratio A, clip(ratio, 1-eps, 1+eps) A))``;
    value loss ``mean(max((V - R)^2, (V_clipped - R)^2))`` with
    ``V_clipped = V_old + clip(V - V_old, -value_clip, value_clip)`` (plain ``mean((V - R)^2)`` if
    ``value_clip`` is None); total ``policy + value_coef * value - entropy_coef * mean(entropy)``.

    Args:
        log_probs: ``[B]`` log-probabilities of the taken actions under the current policy.
        old_log_probs: ``[B]`` the same under the policy that collected them.
        advantages: ``[B]`` (normalised) advantages.
        values: ``[B]`` current value predictions.
        old_values: ``[B]`` value predictions at collection time.
        returns: ``[B]`` value targets.
        entropy: ``[B]`` policy entropy per sample.
        clip: surrogate clip range ``eps``.
        value_clip: value clip range, or None for no value clipping.
        value_coef: value loss weight.
        entropy_coef: entropy bonus weight.

    Returns:
        ``([] total, parts)`` with parts ``policy``, ``value``, ``entropy``, ``approx_kl``, ``clip_frac``.
    """
    log_ratio = log_probs - old_log_probs
    ratio = log_ratio.exp()
    surr = torch.min(ratio * advantages, ratio.clamp(1.0 - clip, 1.0 + clip) * advantages)
    policy = -surr.mean()
    if value_clip is None:
        value = (values - returns).square().mean()
    else:
        v_clipped = old_values + (values - old_values).clamp(-value_clip, value_clip)
        value = torch.max((values - returns).square(), (v_clipped - returns).square()).mean()
    ent = entropy.mean()
    total = policy + value_coef * value - entropy_coef * ent
    with torch.no_grad():
        approx_kl = ((ratio - 1.0) - log_ratio).mean()
        clip_frac = ((ratio - 1.0).abs() > clip).float().mean()
    return total, {"policy": policy, "value": value, "entropy": ent, "approx_kl": approx_kl, "clip_frac": clip_frac}


def adapt_learning_rate(
    lr: float, kl: float, target_kl: float, factor: float = 1.5, lr_min: float = 1e-5, lr_max: float = 1e-2
) -> float:
    """KL-adaptive step size: shrink by ``factor`` if ``kl > 2 target``, grow if ``kl < target / 2``.

    Within ``[lr_min, lr_max]``; a rate outside it only moves the way the KL asks (never grown when the KL is
    too high, never cut when it is too low).
    """
    if kl > 2.0 * target_kl:
        return min(lr, max(lr / factor, lr_min))
    if kl < 0.5 * target_kl:
        return max(lr, min(lr * factor, lr_max))
    return lr


def normalize_advantages(adv: torch.Tensor, sync: Sync | None = None) -> torch.Tensor:
    """``[B]`` -> ``(adv - mean) / (std + 1e-8)`` with the unbiased std; with ``sync``, over every process's ``adv``."""
    if sync is None:
        return (adv - adv.mean()) / (adv.std() + 1e-8)
    s = sync.sum(torch.stack((torch.tensor(float(adv.numel()), device=adv.device), adv.sum())))
    mean = s[1] / s[0]
    var = sync.sum((adv - mean).square().sum()) / (s[0] - 1.0)
    return (adv - mean) / (var.sqrt() + 1e-8)


def ppo_update(
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    storage: RolloutStorage,
    hp: PPOConfig,
    generator: torch.Generator | None = None,
    sync: Sync | None = None,
) -> dict[str, float]:
    """Run the PPO epochs over a filled storage (advantages and returns already computed).

    Advantages are normalised per minibatch. With ``sync`` (several processes, each with its own
    storage), minibatch ``i`` is the union of every process's minibatch ``i``: advantages are
    normalised over it, gradients averaged, and the KL that adapts the step size is the mean over
    processes, so all processes take the same steps. A minibatch whose loss or gradient is not finite
    takes no step (:func:`ampkit.nn.guarded_step`) and is left out of the means. Returns the
    mean of each loss part, the final learning rate, ``ppo/steps`` taken and ``ppo/skipped_steps``.
    """
    sums: dict[str, float] = {}
    count = skipped = 0
    device = next(model.parameters()).device  # the storage stays where the rollout wrote it (the CPU)
    for _ in range(hp.epochs):
        for batch in storage.minibatches(hp.minibatches, generator=generator):
            mb = {k: v.to(device) for k, v in batch.items()}
            adv = normalize_advantages(mb["advantages"], sync)
            log_probs, entropy, values = model.evaluate(mb["obs"], mb["actions"])  # type: ignore[operator]
            loss, parts = ppo_loss(
                log_probs, mb["log_probs"], adv, values, mb["values"], mb["returns"], entropy,
                hp.clip, hp.value_clip, hp.value_coef, hp.entropy_coef,
            )  # fmt: skip
            if not guarded_step(optimizer, loss, model.parameters(), hp.max_grad_norm, sync):
                skipped += 1
                continue
            if hp.target_kl is not None and count > 0:  # before any step the KL is 0 by construction
                kl = parts["approx_kl"] if sync is None else sync.sum(parts["approx_kl"].detach()) / sync.world
                for group in optimizer.param_groups:
                    group["lr"] = adapt_learning_rate(group["lr"], float(kl), hp.target_kl)
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + float(v.detach())
            count += 1
    out = {f"ppo/{k}": v / max(count, 1) for k, v in sums.items()}
    out["ppo/lr"] = float(optimizer.param_groups[0]["lr"])
    out["ppo/steps"], out["ppo/skipped_steps"] = float(count), float(skipped)
    return out
