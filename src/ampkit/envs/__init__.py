"""Environments: the VecEnv contract, a registry by name, and the registered environments.

The contract and its protocols live in :mod:`ampkit.envs.vec_env`, the registry in
:mod:`ampkit.envs.registry`.
"""

from __future__ import annotations

from typing import Any

from ampkit.envs.registry import (
    ENV_CONFIG_TYPES,
    EnvConfig,
    EnvEntry,
    build_env,
    env_config_with,
    get_env,
    list_envs,
    make_env,
    register,
)
from ampkit.envs.vec_env import VecEnv


def to_gymnasium(env: VecEnv, action_bound: float | None = None) -> Any:
    """``env`` as a ``gymnasium.vector.VectorEnv`` (see :mod:`ampkit.envs.gym_adapter`)."""
    from ampkit.envs.gym_adapter import to_gymnasium as _to_gym

    return _to_gym(env, action_bound)


__all__ = [
    "ENV_CONFIG_TYPES", "EnvConfig", "EnvEntry", "VecEnv", "build_env", "env_config_with", "get_env", "list_envs",
    "make_env", "register", "to_gymnasium",
]  # fmt: skip
