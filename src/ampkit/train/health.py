"""Non-finite values during training: found where they appear, repaired where that is sound, else refused.

- **Environment steps:** a row of the observation, task reward, AMP window or terminal
  observation holding a NaN or inf marks that environment broken. The trainer resets it
  (:meth:`ampkit.envs.VecEnv.reset_envs`), ends its episode as a termination (no bootstrap from
  a broken state), zeroes its row in what is stored, and counts it in ``health/nonfinite_envs``.
  Simulations that blow up are caught earlier, in :class:`ampkit.sim.BatchSim`; the character
  environments count them in ``extras["health/sim_resets"]``.
- **Style rewards:** a non-finite discriminator output becomes a zero reward, counted in
  ``health/nonfinite_style_rewards``.
- **Optimiser steps:** a PPO minibatch or a discriminator step with a non-finite loss or gradient
  takes no step (:func:`ampkit.nn.guarded_step`); ``ppo/skipped_steps``, ``disc/skipped_steps``.
- **Weights:** after every update the networks are checked; non-finite weights, or
  ``max_skipped_iterations`` iterations in a row whose every PPO step was skipped, stop the run
  with :class:`NonFiniteError`. The last checkpoint stays as it was.
- **Checkpoints:** a state holding a non-finite float is never written (:func:`require_finite_state`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

import torch

from ampkit.errors import NonFiniteError


def bad_rows(*tensors: torch.Tensor) -> torch.Tensor:
    """``[N]`` bool: rows where any of ``tensors`` (each ``[N]`` or ``[N, ...]``) holds a NaN or inf."""
    out = torch.zeros(tensors[0].shape[0], dtype=torch.bool)
    for t in tensors:
        fin = torch.isfinite(t)
        out |= ~(fin if fin.dim() == 1 else fin.flatten(1).all(dim=1))
    return out


def zero_rows(t: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """A copy of ``t [N, ...]`` with ``rows [N]`` (bool) set to zero."""
    out = t.clone()
    out[rows] = 0
    return out


def _tensors(state: Any, prefix: str = "") -> Iterator[tuple[str, torch.Tensor]]:
    """``(dotted name, tensor)`` for every tensor in a nest of dicts, lists and tuples."""
    if isinstance(state, torch.Tensor):
        yield prefix, state
    elif isinstance(state, Mapping):
        for k, v in state.items():
            yield from _tensors(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(state, list | tuple):
        for i, v in enumerate(state):
            yield from _tensors(v, f"{prefix}.{i}" if prefix else str(i))


def nonfinite_entries(state: Any) -> list[str]:
    """Dotted names of the floating-point tensors in ``state`` (nested dicts/lists) with a NaN or inf."""
    return [k for k, t in _tensors(state) if t.is_floating_point() and not bool(torch.isfinite(t).all())]


def require_finite_state(state: Any, where: str) -> None:
    """Raise :class:`NonFiniteError` naming the entries if ``state`` holds a non-finite float.

    Args:
        state: a checkpoint state (nested dicts of tensors and numbers).
        where: what is being written, for the message (a path).
    """
    bad = nonfinite_entries(state)
    if bad:
        shown = ", ".join(bad[:5]) + (f" and {len(bad) - 5} more" if len(bad) > 5 else "")
        raise NonFiniteError(
            f"{where}: not written, the training state holds NaN or inf in {shown}; the previous checkpoint is "
            "kept. Resume from it with a smaller learning rate (--set ppo.learning_rate=..., amp.learning_rate=...)"
        )


class HealthCounter:
    """Counts the non-finite repairs of one iteration and the iterations in a row whose PPO update was all skipped."""

    def __init__(self, max_skipped_iterations: int) -> None:
        """``max_skipped_iterations``: iterations in a row with every PPO step skipped before the run stops."""
        self.max_skipped_iterations = max_skipped_iterations
        self.counts: dict[str, float] = {}
        self.skipped_in_a_row = 0

    def add(self, key: str, n: int | float) -> None:
        """Add ``n`` to ``health/{key}`` for this iteration (zero adds nothing)."""
        if n:
            self.counts[f"health/{key}"] = self.counts.get(f"health/{key}", 0.0) + float(n)

    def take(self) -> dict[str, float]:
        """This iteration's counts (only those that happened), and start the next iteration's."""
        out, self.counts = self.counts, {}
        return out

    def check_update(
        self, iteration: int, ppo_stats: Mapping[str, float], networks: Mapping[str, torch.nn.Module]
    ) -> None:
        """After an update: stop if weights are not finite or PPO has skipped too long.

        Args:
            iteration: the iteration just updated (for the message).
            ppo_stats: :func:`ampkit.rl.ppo.ppo_update`'s statistics (``ppo/steps``, ``ppo/skipped_steps``).
            networks: ``{name: module}`` whose parameters and buffers must be finite.

        Raises:
            NonFiniteError: naming the network and the entries, and what to do.
        """
        for name, net in networks.items():
            bad = nonfinite_entries(net.state_dict())
            if bad:
                raise NonFiniteError(
                    f"iteration {iteration}: the {name}'s weights became NaN or inf ({', '.join(bad[:3])}); "
                    "training stopped without writing a checkpoint. Resume from the last one with a smaller "
                    "learning rate or a larger max_grad_norm clip"
                )
        if ppo_stats.get("ppo/skipped_steps", 0.0) and not ppo_stats.get("ppo/steps", 1.0):
            self.skipped_in_a_row += 1
        else:
            self.skipped_in_a_row = 0
        if self.skipped_in_a_row >= self.max_skipped_iterations:
            raise NonFiniteError(
                f"iteration {iteration}: every PPO step of the last {self.skipped_in_a_row} iterations had a NaN or "
                "inf loss or gradient, so none was taken; training stopped. Usual causes: a learning rate too large "
                "(ppo.learning_rate), or observations or rewards out of range (see health/* in metrics.jsonl). "
                "Resume from the last checkpoint with a smaller --set ppo.learning_rate=..."
            )


def reset_broken(
    env: Any, bad: torch.Tensor, rows: tuple[torch.Tensor, ...], counter: HealthCounter
) -> list[torch.Tensor]:
    """Reset the environments ``bad [N]`` whose step gave NaN or inf, and count them.

    Args:
        env: the :class:`ampkit.envs.VecEnv` that stepped.
        bad: ``[N]`` bool, from :func:`bad_rows`.
        rows: that step's ``[N, ...]`` outputs, the next observation first.
        counter: adds ``health/nonfinite_envs``.

    Returns:
        ``rows`` with the broken rows zeroed, the first with the reset environments' fresh observations.

    Raises:
        NonFiniteError: the environment cannot reset single environments, or is broken even after a reset.
    """
    ids = torch.nonzero(bad).squeeze(-1)
    name = type(env).__name__
    if not hasattr(env, "reset_envs"):
        raise NonFiniteError(
            f"{name} returned NaN or inf for {ids.numel()} environments and has no reset_envs() to reset them "
            "(see ampkit.envs.VecEnv)"
        )
    counter.add("nonfinite_envs", ids.numel())
    out = [zero_rows(r, bad) for r in rows]
    fresh = env.reset_envs(ids)
    if not bool(torch.isfinite(fresh).all()):
        raise NonFiniteError(f"{name}: observations are NaN or inf even right after a reset; check the environment")
    out[0][ids] = fresh
    return out
