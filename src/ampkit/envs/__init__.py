"""Environments: the VecEnv contract, a registry by name, and the registered environments.

To add an environment, call :func:`register` with an :class:`EnvEntry` (usually at the bottom of
this file): a factory ``make(num_envs, seed) -> VecEnv`` and the training-config overrides that
suit it (dotted field names of :class:`ampkit.train.config.TrainConfig`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ampkit.envs.vec_env import VecEnv
from ampkit.errors import ConfigError


@dataclass(frozen=True)
class EnvEntry:
    """A registered environment."""

    name: str
    """Registry name, used as ``ampkit train --env NAME``."""
    character: str
    """The character it simulates (``point`` for toy environments)."""
    task: str
    """Short task name."""
    description: str
    """One line for ``ampkit envs``."""
    make: Callable[[int, int], VecEnv]
    """``make(num_envs, seed)`` builds the environment."""
    config_overrides: dict[str, Any] = field(default_factory=dict)
    """Training defaults for this environment, as dotted TrainConfig field names, e.g. ``{"ppo.gamma": 0.95}``."""


_REGISTRY: dict[str, EnvEntry] = {}


def register(entry: EnvEntry) -> None:
    """Add an environment to the registry (a name may be registered once)."""
    if entry.name in _REGISTRY:
        raise ValueError(f"environment {entry.name!r} is already registered")
    _REGISTRY[entry.name] = entry


def get_env(name: str) -> EnvEntry:
    """The registry entry called ``name``."""
    if name not in _REGISTRY:
        raise ConfigError(f"--env {name!r} is not registered; choose one of {sorted(_REGISTRY)} (see `ampkit envs`)")
    return _REGISTRY[name]


def list_envs() -> list[EnvEntry]:
    """All registered environments, in registration order."""
    return list(_REGISTRY.values())


def _make_toy(num_envs: int, seed: int) -> VecEnv:
    from ampkit.envs.toy_style import ToyStyleEnv

    return ToyStyleEnv(num_envs, seed)


register(
    EnvEntry(
        name="toy-style",
        character="point",
        task="reach goals",
        description="2D point reaching goals; its reference motion zig-zags at a steady speed (learns in ~1 min)",
        make=_make_toy,
        config_overrides={
            "total_steps": 150_000,
            "num_envs": 64,
            "rollout_steps": 32,
            "ppo.actor_hidden": (64, 64),
            "ppo.critic_hidden": (64, 64),
            "ppo.learning_rate": 1e-3,
            "ppo.gamma": 0.95,
            "ppo.init_log_std": -1.0,
            "ppo.learn_std": True,
            "amp.hidden": (64, 64),
            "amp.learning_rate": 1e-3,
            "amp.replay_capacity": 20_000,
        },
    )
)

__all__ = ["EnvEntry", "VecEnv", "get_env", "list_envs", "register"]
