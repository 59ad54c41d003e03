"""What a trainer is built from: a config's policy and environments, and an environment's resumable state."""

from __future__ import annotations

import dataclasses
from typing import Any

import torch

from ampkit.envs import VecEnv, build_env
from ampkit.envs.character_config import CharacterEnvConfig
from ampkit.errors import ConfigError
from ampkit.rl.policy import ActorCritic
from ampkit.train.config import TrainConfig, resolved
from ampkit.train.distributed import rank_seed


def build_policy(cfg: TrainConfig, env: VecEnv, device: torch.device | None = None) -> ActorCritic:
    """The actor-critic that ``cfg`` describes for ``env`` (initialised on the CPU, then moved to ``device``)."""
    return ActorCritic.from_config(cfg.ppo, env.obs_dim, env.action_dim).to(device or torch.device("cpu"))


def make_train_env(cfg: TrainConfig, rank: int = 0) -> VecEnv:
    """Rank ``rank``'s environment of a training config (its ``clips`` replace the environment's own, if given)."""
    return build_env(_env_config(cfg), cfg.num_envs, rank_seed(cfg.seed, rank))


def _env_config(cfg: TrainConfig) -> Any:
    env_cfg = resolved(cfg).env_config
    assert env_cfg is not None
    return env_cfg


def make_eval_env(cfg: TrainConfig, num_envs: int, seed: int) -> VecEnv:
    """A run's environment (from its saved environment config) at another size and seed, to evaluate in.

    Its reference-state starts are uniform over each clip's time (``adaptive_starts`` off): a sampler that
    learns where the policy falls would move an evaluation's starts to them (on the humanoid jump it put
    them at 0.75 s of the clip: 59 falls in 64 env-minutes, 11 from uniform starts), so that fall rates
    would depend on how the run was trained and on the evaluation's own falls.
    """
    env_cfg = _env_config(cfg)
    if isinstance(env_cfg, CharacterEnvConfig) and env_cfg.adaptive_starts is not None:
        env_cfg = dataclasses.replace(env_cfg, adaptive_starts=None)
    return build_env(env_cfg, num_envs, seed)


def env_state(env: VecEnv) -> dict[str, Any]:
    """An environment's full state for exact resume: its own ``state_dict()`` (the VecEnv contract)."""
    if not isinstance(env, VecEnv):
        raise ConfigError(
            f"{type(env).__name__} has no state_dict()/load_state_dict(): the VecEnv contract needs both for "
            "checkpoints (see ampkit.envs.vec_env)"
        )
    return env.state_dict()
