"""``toy-multistyle``: the ``toy-style`` point agent with several commanded styles (Multi-AMP).

Each style is a reference motion with its own speed and swing (by default: a 1 m/s zig-zag
of +-45 degrees, and a straight 1.5 m/s glide). The policy observation ends with the one-hot
style command; ``extras["style_ids"]`` says which style was commanded when each AMP window
was produced, so the trainer can reward it with that style's discriminator only. Commands
are redrawn at reset and, with probability ``switch_prob`` per step, mid-episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch

from ampkit.envs.style_command import StyleCommand
from ampkit.envs.toy_style import ToyStyleConfig, ToyStyleEnv, _rot, reference_velocities
from ampkit.errors import ConfigError


@dataclass(frozen=True)
class ToyStyleSpec:
    """One style's reference motion."""

    speed: float
    """Reference speed (m/s)."""
    swing: float
    """Angle (rad) the direction swings either side of the travel direction on alternate steps."""
    has_data: bool = True
    """False: a data-free skill (no reference, no discriminator, no style reward)."""


@dataclass(frozen=True)
class ToyMultiStyleConfig:
    """The multi-style toy environment."""

    base: ToyStyleConfig = ToyStyleConfig()
    """Dynamics, task and AMP window of the underlying toy environment."""
    styles: tuple[ToyStyleSpec, ...] = (ToyStyleSpec(1.0, math.pi / 4), ToyStyleSpec(1.5, 0.0))
    """The styles, in command order."""
    switch_prob: float = 0.0
    """Per-step probability of redrawing an environment's style command mid-episode."""

    def __post_init__(self) -> None:
        if len(self.styles) < 1:
            raise ConfigError("ToyMultiStyleConfig.styles needs at least one style")
        if not any(s.has_data for s in self.styles):
            raise ConfigError("ToyMultiStyleConfig.styles: at least one style must have reference data")


class ToyMultiStyleEnv(ToyStyleEnv):
    """``N`` point agents with a style command each; implements the VecEnv contract plus styles."""

    def __init__(self, num_envs: int, seed: int = 0, cfg: ToyMultiStyleConfig | None = None) -> None:
        """Build the environments and one reference set per style with data."""
        self.multi = cfg or ToyMultiStyleConfig()
        self.num_styles = len(self.multi.styles)
        super().__init__(num_envs, seed, self.multi.base)
        self.obs_dim = ToyStyleEnv.obs_dim + self.num_styles
        self.style_refs = {
            s: reference_velocities(1024, 32, replace(self.cfg, ref_speed=spec.speed, ref_swing=spec.swing), self.gen)
            for s, spec in enumerate(self.multi.styles)
            if spec.has_data
        }
        self.command = StyleCommand(num_envs, self.num_styles, self.multi.switch_prob, self.gen)

    def state_dict(self) -> dict[str, torch.Tensor]:
        """:meth:`ToyStyleEnv.state_dict` plus the style commands."""
        return {**super().state_dict(), **{f"command_{k}": v for k, v in self.command.state_dict().items()}}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`state_dict` output."""
        super().load_state_dict(state)
        self.command.load_state_dict({k[8:]: v for k, v in state.items() if k.startswith("command_")})

    def force_style(self, style: int | None) -> None:
        """Command every environment to ``style`` from now on (None: random commands again), for evaluation."""
        self.command.force(style)

    @property
    def has_data(self) -> tuple[bool, ...]:
        """Per style, whether it has reference motion."""
        return tuple(s.has_data for s in self.multi.styles)

    def sample_reference_amp_obs_styles(
        self, n: int, generator: torch.Generator | None = None
    ) -> dict[int, torch.Tensor]:
        """``{style: [n, 2K]}`` reference windows of every style with data."""
        return {s: self._reference_frames(n, ref, generator)[0].reshape(n, -1) for s, ref in self.style_refs.items()}

    def sample_reference_amp_obs(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``[n, 2K]`` windows pooled over the styles with data (for single-prior use)."""
        per = self.sample_reference_amp_obs_styles(n, generator)
        pooled = torch.cat(list(per.values()))
        return pooled[torch.randperm(pooled.shape[0], generator=self.gen if generator is None else generator)[:n]]

    def _reset_ids(self, ids: torch.Tensor) -> None:
        """New commands, then reference-state initialisation from each env's commanded style."""
        if ids.shape[0] == 0:
            return
        self.command.reset(ids)
        super()._reset_ids(ids)  # positions, goals, clocks; history and velocities refined below
        for s, ref in self.style_refs.items():
            sub = ids[self.command.ids[ids] == s]
            if sub.numel():
                frames, v_prev, v = self._reference_frames(sub.shape[0], ref)
                yaw = 2 * math.pi * torch.rand(sub.shape[0], generator=self.gen)
                self.vel_prev[sub] = _rot(v_prev, yaw)
                self.vel[sub] = _rot(v, yaw)
                self.history.refill(sub, frames)

    def _obs(self) -> torch.Tensor:
        return torch.cat((super()._obs(), self.command.one_hot()), dim=-1)

    def switch_style(self, style: int, obs: torch.Tensor) -> torch.Tensor:
        """Command every environment to ``style`` now, mid-episode (held from then on); the observation with it."""
        self.command.force(style)
        return self._obs()

    def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
        """Step as ``toy-style``; ``extras["style_ids"]`` is the command each window was made under.

        A switch after the step is in the returned observation and, where the episode goes on, in
        ``extras["terminal_obs"]`` (which equals ``obs`` there).
        """
        style_ids = self.command.ids.clone()
        obs, reward, dones, extras = super().step(actions)
        extras["style_ids"] = style_ids
        if self.command.step().any():
            obs = self._obs()
            extras["terminal_obs"] = torch.where(dones.unsqueeze(-1), extras["terminal_obs"], obs)
        return obs, reward, dones, extras
