"""The batched environment contract that the trainer needs, and nothing more.

``step`` returns ``(obs, rewards, dones, extras)``. ``dones`` is termination *or* time-out;
``extras`` carries:

- ``"time_outs"``: ``[N]`` bool, the episode was cut by the time limit (bootstrap from it);
- ``"amp_obs"``: ``[N, amp_obs_dim]`` the AMP feature window ending at the state this step
  reached, taken *before* any reset (so a terminal transition keeps its own final frame);
- ``"terminal_obs"``: ``[N, obs_dim]`` the policy observation of that state before reset
  (equal to ``obs`` where the episode goes on), for time-out bootstrapping;
- ``"style_ids"`` (a :class:`StyledEnv` only): ``[N]`` long, the style commanded when each window was made.

Reset environments are reset inside ``step``; their AMP history is refilled from the reference
so the next window holds no frames of the previous episode. Each environment saves and restores
its own state (``state_dict`` / ``load_state_dict``), composing those of the parts it owns (its
simulator, task, style command, randomiser); nobody walks its attributes.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import torch

from ampkit.envs.randomization import Range


@runtime_checkable
class VecEnv(Protocol):
    """``N`` environments stepped together with torch tensors."""

    num_envs: int
    """``N``."""
    obs_dim: int
    """Policy observation size."""
    action_dim: int
    """Action size."""
    amp_obs_dim: int
    """Length of a flattened AMP feature window (``K * F``)."""
    max_episode_length: int
    """Time limit in control steps."""
    dt: float
    """Control step in seconds."""

    def reset(self) -> torch.Tensor:
        """Reset every environment; returns ``[N, obs_dim]`` observations."""
        ...

    def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
        """Apply ``[N, action_dim]`` actions; returns ``(obs, task_rewards [N], dones [N], extras)``."""
        ...

    def reset_envs(self, ids: torch.Tensor) -> torch.Tensor:
        """Reset environments ``ids [n]`` now, as ``step`` resets finished ones; their ``[n, obs_dim]`` observations.

        The trainer calls it for environments whose step returned NaN or inf (:mod:`ampkit.train.health`).
        """
        ...

    def sample_reference_amp_obs(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``[n, amp_obs_dim]`` feature windows drawn from the reference motions.

        ``generator`` is the random source (default: the environment's own).
        """
        ...

    def state_dict(self) -> dict[str, Any]:
        """Everything the next steps depend on (tensors and generator states), for exact resume."""
        ...

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output into an environment built with the same config and size."""
        ...


@runtime_checkable
class StyledEnv(VecEnv, Protocol):
    """An environment with commanded styles (Multi-AMP); every step's ``extras["style_ids"]`` is ``[N]`` long."""

    num_styles: int
    """Number of styles, data-free ones included."""

    @property
    def has_data(self) -> tuple[bool, ...]:
        """Per style, whether it has reference motion (False: a data-free skill)."""
        ...

    def sample_reference_amp_obs_styles(
        self, n: int, generator: torch.Generator | None = None
    ) -> dict[int, torch.Tensor]:
        """``{style: [n, amp_obs_dim]}`` reference windows of every style with data."""
        ...

    def force_style(self, style: int | None) -> None:
        """Command every environment to ``style`` from now on (None: random commands again)."""
        ...


@runtime_checkable
class CurriculumEnv(VecEnv, Protocol):
    """An environment whose ranges (task speed, randomisation) a curriculum may widen."""

    def set_curriculum_range(self, target: str, value: Range) -> None:
        """Make the draws that follow use range ``value`` for ``target`` (a task speed, a randomised parameter)."""
        ...


def style_data(env: VecEnv) -> tuple[bool, ...]:
    """Per style, whether it has data: the env's own for a :class:`StyledEnv`, else one style with data."""
    return env.has_data if isinstance(env, StyledEnv) else (True,)


def reference_by_style(env: VecEnv, n: int, generator: torch.Generator | None = None) -> dict[int, torch.Tensor]:
    """``{style: [n, amp_obs_dim]}`` reference windows; ``{0: ...}`` for a single-style env."""
    if isinstance(env, StyledEnv):
        return env.sample_reference_amp_obs_styles(n, generator)
    return {0: env.sample_reference_amp_obs(n, generator)}
