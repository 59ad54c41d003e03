"""Domain randomisation as composable configs, sampled for all environments at once.

Each randomised quantity is a :class:`Range` (uniform) in a frozen config; ``None`` turns it
off. :func:`sample_parameters` draws one value per environment (per body for masses) as
batched tensors, and :func:`resample` redraws only the environments being reset, so episodes
see one fixed draw each. Action delay and observation noise are applied in torch here; the
physical parameters (friction, mass, PD gains) are written into the simulator by the
environment that owns it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from ampkit.errors import ConfigError


@dataclass(frozen=True)
class Range:
    """A closed interval ``[low, high]`` sampled uniformly."""

    low: float
    """Lower bound."""
    high: float
    """Upper bound (``>= low``)."""

    def __post_init__(self) -> None:
        if not self.low <= self.high:
            raise ConfigError(f"Range({self.low}, {self.high}): low must be <= high")

    def sample(self, shape: tuple[int, ...], generator: torch.Generator | None = None) -> torch.Tensor:
        """Uniform draws of ``shape``."""
        return self.low + (self.high - self.low) * torch.rand(shape, generator=generator)

    @property
    def mean(self) -> float:
        """Mean of the uniform distribution."""
        return 0.5 * (self.low + self.high)

    @property
    def std(self) -> float:
        """Standard deviation of the uniform distribution."""
        return (self.high - self.low) / 12**0.5


@dataclass(frozen=True)
class DomainRandomizationConfig:
    """Which physical and sensing quantities vary between episodes, and how much."""

    friction: Range | None = None
    """Ground friction coefficient (sliding), e.g. ``Range(0.5, 1.25)``."""
    mass_scale: Range | None = None
    """Multiplier on each body's mass, drawn per body, e.g. ``Range(0.9, 1.1)``."""
    pd_gain_scale: Range | None = None
    """Multiplier on every joint's stiffness and damping, drawn per env, e.g. ``Range(0.8, 1.2)``."""
    action_delay: tuple[int, int] = (0, 0)
    """Inclusive range of control steps by which actions reach the actuators."""
    push_interval_s: float | None = None
    """Seconds between random pushes (each env on its own phase); None: no pushes."""
    push_velocity: Range = field(default_factory=lambda: Range(0.0, 0.5))
    """Magnitude of the horizontal root velocity change of a push, m/s."""
    obs_noise_std: float = 0.0
    """Standard deviation of Gaussian noise added to policy observations."""

    def __post_init__(self) -> None:
        lo, hi = self.action_delay
        if not 0 <= lo <= hi:
            raise ConfigError(f"action_delay = {self.action_delay}: need 0 <= min <= max control steps")
        if self.push_interval_s is not None and self.push_interval_s <= 0:
            raise ConfigError(f"push_interval_s = {self.push_interval_s}: must be > 0 seconds, or None for no pushes")
        if self.obs_noise_std < 0:
            raise ConfigError(f"obs_noise_std = {self.obs_noise_std}: must be >= 0")


@dataclass
class RandomizedParameters:
    """One draw per environment. Absent quantities are ``None``."""

    friction: torch.Tensor | None
    """``[N]`` friction coefficients."""
    mass_scale: torch.Tensor | None
    """``[N, nbody]`` mass multipliers."""
    pd_gain_scale: torch.Tensor | None
    """``[N]`` gain multipliers."""
    action_delay: torch.Tensor
    """``[N]`` long, control steps of delay."""
    push_phase: torch.Tensor | None
    """``[N]`` each env's offset into the push period (seconds, uniform in it): the first push is applied
    ``interval - push_phase - dt`` after the reset (before that control step's physics), then every ``interval``."""


def sample_parameters(
    cfg: DomainRandomizationConfig, num_envs: int, num_bodies: int, generator: torch.Generator | None = None
) -> RandomizedParameters:
    """Draw every randomised quantity for ``num_envs`` environments."""
    lo, hi = cfg.action_delay
    return RandomizedParameters(
        friction=cfg.friction.sample((num_envs,), generator) if cfg.friction else None,
        mass_scale=cfg.mass_scale.sample((num_envs, num_bodies), generator) if cfg.mass_scale else None,
        pd_gain_scale=cfg.pd_gain_scale.sample((num_envs,), generator) if cfg.pd_gain_scale else None,
        action_delay=torch.randint(lo, hi + 1, (num_envs,), generator=generator),
        push_phase=Range(0.0, cfg.push_interval_s).sample((num_envs,), generator) if cfg.push_interval_s else None,
    )


def resample(
    params: RandomizedParameters,
    cfg: DomainRandomizationConfig,
    ids: torch.Tensor,
    generator: torch.Generator | None = None,
) -> None:
    """Redraw the parameters of the environments ``ids`` (in place), e.g. at their reset."""
    n = int(ids.numel())
    if n == 0:
        return
    fresh = sample_parameters(cfg, n, params.mass_scale.shape[1] if params.mass_scale is not None else 1, generator)
    for name in ("friction", "mass_scale", "pd_gain_scale", "action_delay", "push_phase"):
        old, new = getattr(params, name), getattr(fresh, name)
        if old is not None and new is not None:
            old[ids] = new


class ActionDelay:
    """A ring buffer that hands each environment the action from ``delay[i]`` steps ago."""

    def __init__(self, num_envs: int, action_dim: int, max_delay: int) -> None:
        """Allocate ``[max_delay + 1, N, A]`` zeros."""
        self.buffer = torch.zeros(max_delay + 1, num_envs, action_dim)
        self.head = 0

    def push(self, actions: torch.Tensor, delay: torch.Tensor) -> torch.Tensor:
        """Store ``[N, A]`` actions; return the delayed ones, ``[N, A]`` (no loop over envs)."""
        size = self.buffer.shape[0]
        self.head = (self.head + 1) % size
        self.buffer[self.head] = actions
        slot = (self.head - delay.clamp(max=size - 1)) % size
        return self.buffer[slot, torch.arange(actions.shape[0])]

    def reset(self, ids: torch.Tensor, actions: torch.Tensor | None = None) -> None:
        """Fill the history of envs ``ids`` with ``actions`` ``[len(ids), A]`` (default zeros)."""
        self.buffer[:, ids] = 0.0 if actions is None else actions.to(self.buffer.dtype)


def add_observation_noise(obs: torch.Tensor, std: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """``obs + N(0, std^2)``, elementwise. ``[N, D] -> [N, D]``."""
    if std == 0.0:
        return obs
    return obs + std * torch.randn(obs.shape, generator=generator, dtype=obs.dtype)


def push_velocity(cfg: DomainRandomizationConfig, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """``[n, 3]`` horizontal root velocity changes: uniform direction, magnitude from ``cfg.push_velocity``."""
    angle = 2 * torch.pi * torch.rand(n, generator=generator)
    mag = cfg.push_velocity.sample((n,), generator)
    return torch.stack((mag * torch.cos(angle), mag * torch.sin(angle), torch.zeros(n)), dim=-1)
