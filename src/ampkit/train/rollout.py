"""Deterministic episodes of a trained character policy from the clip's start, beside the reference.

Used by ``ampkit eval`` (DTW pose error, ``--record``), by the trainer's periodic evaluation and
by ``ampkit render`` (:func:`rollout_states`). Recording runs with early termination off, so a
fall stays in the motion (and is reported in :attr:`Episode.fallen`) instead of cutting it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit import rotations as R
from ampkit.envs import get_env, make_env
from ampkit.envs.character_env import CharacterEnv
from ampkit.errors import ConfigError
from ampkit.eval.dtw import pose_error_dtw
from ampkit.rl.policy import ActorCritic
from ampkit.state import BodyState
from ampkit.train.config import TrainConfig


@dataclass
class Episode:
    """One deterministic episode, frame 0 being the reset state at the clip's start."""

    policy: BodyState
    """``[T]`` simulated states at times ``k / fps``."""
    reference: BodyState
    """``[T]`` reference states of the clip at the same times."""
    fallen: torch.Tensor
    """``[T]`` bool: a non-foot body touched the ground at that frame (frame 0 is False)."""
    task_rewards: torch.Tensor
    """``[T - 1]`` task rewards of the steps."""
    fps: float
    """Frames per second (the control rate)."""
    character: str
    """Character name."""
    clip: str
    """Name of the reference clip."""

    @property
    def fell(self) -> bool:
        """Whether the character fell at any frame."""
        return bool(self.fallen.any())


def _stack(states: list[BodyState]) -> BodyState:
    return BodyState(**{k: torch.cat([getattr(s, k) for s in states]) for k in states[0].as_dict()})


def character_env_for(cfg: TrainConfig, num_envs: int, seed: int, **overrides: Any) -> CharacterEnv:
    """The run's character environment (its clips), with env-config ``overrides``; ConfigError for toy envs."""
    entry = get_env(cfg.env)
    if entry.env_config is None:
        raise ConfigError(f"run env {cfg.env!r} is not a character environment (no clips to compare against)")
    if cfg.clips:
        overrides = {"clips": cfg.clips, **overrides}
    overrides.setdefault("threads", 1)
    env = make_env(cfg.env, num_envs, seed, **overrides)
    assert isinstance(env, CharacterEnv)
    return env


@torch.no_grad()
def run_episode(policy: ActorCritic, cfg: TrainConfig, seconds: float, clip: int = 0, seed: int = 0) -> Episode:
    """Run the deterministic policy for ``seconds`` from the start of the run's clip number ``clip``."""
    probe = character_env_for(cfg, 1, seed)
    nclips = probe.lib.num_clips
    if not 0 <= clip < nclips:
        raise ConfigError(f"clip index {clip} out of range: the run has {nclips} clips")
    env = character_env_for(
        cfg, 1, seed, rsi_prob=0.0, early_termination=(False,) * nclips, max_episode_seconds=seconds + 1.0
    )
    steps = max(1, round(seconds / env.dt))
    ids = torch.tensor([clip])
    obs = env.reset_at(ids, torch.zeros(1))
    states = [env.state.index(slice(0, 1))]
    fallen = [torch.zeros(1, dtype=torch.bool)]
    rewards = []
    for _ in range(steps):
        action, _, _ = policy.act(obs, deterministic=True)
        obs, r, _, extras = env.step(action)
        states.append(env.state.index(slice(0, 1)))
        fallen.append(extras["fallen"])
        rewards.append(r)
    times = torch.arange(steps + 1, dtype=torch.float64) * env.dt
    ref = env.lib.sample(ids.expand(steps + 1), times)
    return Episode(
        policy=_stack(states), reference=ref, fallen=torch.cat(fallen), task_rewards=torch.cat(rewards),
        fps=1.0 / env.dt, character=env.spec.name, clip=env.lib.clip_names[clip],
    )  # fmt: skip


def heading_local_positions(state: BodyState, heading_offset: tuple[float, ...]) -> np.ndarray:
    """``[T, nbody, 3]`` body positions relative to the root, rotated into each frame's heading frame."""
    off = torch.tensor(heading_offset, dtype=torch.float64).expand(len(state.root_rot), 4)
    q = R.quat_mul(state.root_rot.double(), off)
    inv = R.heading_quat_inv(q)  # [T, 4]
    rel = state.body_pos.double() - state.root_pos.double()[:, None]
    local = R.quat_rotate(inv[:, None].expand(*rel.shape[:-1], 4), rel)
    return local.numpy()


def episode_pose_error(ep: Episode, heading_offset: tuple[float, ...]) -> float:
    """DTW pose error (m, :func:`ampkit.eval.dtw.pose_error_dtw`) of the episode against its reference.

    Root-relative body positions are taken in each character's own heading frame, since an
    imitation policy has no goal heading: turning away from the clip's direction is not a pose error.
    """
    return pose_error_dtw(
        heading_local_positions(ep.policy, heading_offset), heading_local_positions(ep.reference, heading_offset)
    )


def load_run_policy(run_dir: str | Path) -> tuple[TrainConfig, ActorCritic, dict[str, Any]]:
    """``(config, policy with trained weights, checkpoint state)`` of a run directory."""
    from ampkit.train.checkpoint import load_checkpoint
    from ampkit.train.trainer import build_policy_from_dims

    cfg, state = load_checkpoint(run_dir)
    dims = state.get("dims")
    if dims is None:
        raise ConfigError(f"{run_dir}: checkpoint has no 'dims' entry (written by an older ampkit); retrain it")
    policy = build_policy_from_dims(cfg, int(dims[0]), int(dims[1]))
    policy.load_state_dict(state["policy"])
    policy.eval()
    return cfg, policy, state


def rollout_states(run_dir: str | Path, seconds: float = 5.0) -> tuple[BodyState, BodyState, str, float]:
    """``(policy_states [T], reference_states [T], character_name, fps)`` of a run's deterministic episode.

    The episode starts at the first clip's start; ``T = round(seconds * fps) + 1``.
    """
    cfg, policy, _ = load_run_policy(run_dir)
    ep = run_episode(policy, cfg, seconds)
    return ep.policy, ep.reference, ep.character, ep.fps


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
