"""A run directory's policy and environments for evaluation: the glue between a run's config and ``ampkit.eval``.

Used by ``ampkit eval``, by the trainer's periodic evaluation and by ``ampkit render``
(:func:`rollout_states`). The episodes and metrics themselves live in :mod:`ampkit.eval`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit.envs import build_env
from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
from ampkit.errors import ConfigError
from ampkit.eval.character_eval import EvalConfig, evaluate_character
from ampkit.eval.episodes import Episode, run_episodes
from ampkit.rl.policy import ActorCritic
from ampkit.train.config import TrainConfig, resolved


def character_config(cfg: TrainConfig) -> CharacterEnvConfig:
    """The run's saved character-environment config; ConfigError for toy envs."""
    env_cfg = resolved(cfg).env_config
    if not isinstance(env_cfg, CharacterEnvConfig):
        raise ConfigError(f"run env {cfg.env!r} is not a character environment (no clips to compare against)")
    return env_cfg


def character_env_for(cfg: TrainConfig, num_envs: int, seed: int, **overrides: Any) -> CharacterEnv:
    """The run's character environment (its saved config), with env-config ``overrides``; ConfigError for toys."""
    env = build_env(dataclasses.replace(character_config(cfg), **{"threads": 1, **overrides}), num_envs, seed)
    assert isinstance(env, CharacterEnv)
    return env


def num_clips(cfg: TrainConfig) -> int:
    """How many clips the run's character environment holds; ConfigError for toy envs."""
    return len(character_config(cfg).clips)


def eval_env_for(cfg: TrainConfig, num_envs: int, seconds: float, seed: int) -> CharacterEnv:
    """The run's character environment for deterministic evaluation episodes of ``seconds``.

    Early termination is off (a fall stays in the motion) and the episode limit lies past
    ``seconds``, so no environment resets during an evaluation. The simulator uses the run's
    physics threads.
    """
    return character_env_for(
        cfg, num_envs, seed, rsi_prob=0.0, early_termination=(False,) * num_clips(cfg),
        max_episode_seconds=seconds + 1.0, threads=character_config(cfg).threads,
    )  # fmt: skip


def evaluate_run(
    policy: ActorCritic, cfg: TrainConfig, eval_cfg: EvalConfig | None = None, env: CharacterEnv | None = None
) -> dict[str, Any]:
    """:func:`ampkit.eval.character_eval.evaluate_character` on the run's clips.

    ``env`` reuses an environment from :func:`eval_env_for` with ``num_clips * (phases + rsi)``
    environments and an episode limit past ``seconds`` (the trainer keeps one between evaluations).
    """
    e = eval_cfg or EvalConfig()
    if env is None:
        env = eval_env_for(cfg, num_clips(cfg) * (e.phases + e.rsi), e.seconds, e.seed)
    return evaluate_character(policy, env, e)


def run_episode(policy: ActorCritic, cfg: TrainConfig, seconds: float, clip: int = 0, seed: int = 0) -> Episode:
    """One deterministic episode of ``seconds`` from the start of the run's clip number ``clip``."""
    env = eval_env_for(cfg, 1, seconds, seed)
    if not 0 <= clip < env.lib.num_clips:
        raise ConfigError(f"clip index {clip} out of range: the run has {env.lib.num_clips} clips")
    steps = max(1, round(seconds / env.dt))
    return run_episodes(policy, env, torch.tensor([clip]), torch.zeros(1, dtype=torch.float64), steps)[0]


def load_run_policy(run_dir: str | Path) -> tuple[TrainConfig, ActorCritic, dict[str, Any]]:
    """``(config, policy with trained weights, checkpoint state)`` of a run directory: the one loader.

    The sizes come from the config and from the saved weights themselves (``ampkit eval``,
    ``render`` and ``export`` all load a run through here).

    Raises:
        ConfigError: ``run_dir`` holds no checkpoint, or one without a policy.
    """
    from ampkit.train.checkpoint import CHECKPOINT_NAME, load_checkpoint

    cfg, state = load_checkpoint(run_dir)
    sd = state.get("policy")
    if not isinstance(sd, dict) or "obs_norm.mean" not in sd or "log_std" not in sd:
        raise ConfigError(f"{Path(run_dir) / CHECKPOINT_NAME}: no 'policy' state with a normaliser and log_std")
    policy = ActorCritic.from_config(cfg.ppo, int(sd["obs_norm.mean"].shape[0]), int(sd["log_std"].shape[0]))
    policy.load_state_dict(sd)
    policy.eval()
    return cfg, policy, state


def rollout_states(run_dir: str | Path, seconds: float = 5.0) -> Episode:
    """A run's deterministic episode from its first clip's start, ``T = round(seconds * fps) + 1`` frames."""
    cfg, policy, _ = load_run_policy(run_dir)
    return run_episode(policy, cfg, seconds)


def episode_arrays(ep: Episode, joint_names: list[str], body_names: list[str]) -> dict[str, np.ndarray]:
    """The policy's motion in the npz interchange layout of :func:`ampkit.motion.commands.export_arrays`."""
    arrays: dict[str, np.ndarray] = {k: v.double().numpy() for k, v in ep.policy.as_dict().items()}
    arrays.update(
        fps=np.asarray(ep.fps, dtype=np.float64),
        character=np.asarray(ep.character),
        loop=np.asarray(False),
        body_names=np.array(body_names),
        joint_names=np.array(joint_names),
    )
    return arrays
