"""Any ampkit :class:`~ampkit.envs.vec_env.VecEnv` as a ``gymnasium.vector.VectorEnv``.

Other RL libraries (skrl, Stable-Baselines3 through its vec-env wrappers, CleanRL) can then
train on ampkit's environments. Arrays are numpy float32. ampkit environments reset finished
episodes inside ``step``, which is gymnasium's ``SAME_STEP`` autoreset mode: the returned
observation of a finished environment is its first of the next episode, and the last one is
in ``infos["final_obs"]`` (masked by ``infos["_final_obs"]``; ``infos["final_info"]``, masked by
``infos["_final_info"]``, holds that step's info, as gymnasium's own vector environments give it).
The AMP feature window of the state each step reached, taken before any reset, is in
``infos["amp_obs"]`` ``[N, amp_obs_dim]``; reference windows for a discriminator come from
:meth:`GymVecEnv.sample_reference_amp_obs`. A multi-style environment (Multi-AMP: one discriminator per
style) also gives ``infos["style_ids"]`` ``[N]`` (the command each window was made under), ``num_styles``,
``has_data`` and per-style references (:meth:`GymVecEnv.sample_reference_amp_obs_styles`); its pooled
:meth:`GymVecEnv.sample_reference_amp_obs` mixes every style's clips.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode, VectorEnv

from ampkit.envs.vec_env import VecEnv


def _generators(env: Any) -> list[torch.Generator]:
    """The torch generators an environment (and its task, if any) draws from, in a fixed order."""
    found = []
    for obj in (env, getattr(env, "task", None)):
        if obj is None:
            continue
        for name in sorted(vars(obj)):
            if isinstance(getattr(obj, name), torch.Generator):
                found.append(getattr(obj, name))
    return found


class GymVecEnv(VectorEnv):
    """A gymnasium vector environment over an ampkit ``VecEnv``."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, env: VecEnv, action_bound: float | None = None) -> None:
        """Wrap ``env``; the action space is the box ``[-action_bound, action_bound]^action_dim``.

        ``action_bound`` None: the range the environment itself uses (a character's ``action_clip``, 3 by
        default, which ampkit's own trainer acts in; 1 for the toys). Until 2026-12-25 it was 1 for every
        environment, a third of a character's range for a library that clips to the action space.
        """
        self.env = env
        self.num_envs = env.num_envs
        if action_bound is None:
            action_bound = float(getattr(getattr(env, "cfg", None), "action_clip", 1.0))
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (env.obs_dim,), np.float32)
        self.single_action_space = gym.spaces.Box(-action_bound, action_bound, (env.action_dim,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.amp_obs_dim = env.amp_obs_dim
        self.num_styles = int(getattr(env, "num_styles", 1))
        self.has_data: tuple[bool, ...] = tuple(getattr(env, "has_data", (True,)))

    @staticmethod
    def _np(x: torch.Tensor) -> np.ndarray:
        return x.detach().cpu().numpy().astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Reset every environment; a ``seed`` re-seeds the environment's generators first.

        What the environment drew at construction (a toy's reference motion) and what it learnt since
        (adaptive starts' fall rates) stay: two adapters reset with one seed repeat each other only where
        they were built with one seed and are equally fresh.
        """
        if seed is not None:
            for k, g in enumerate(_generators(self.env)):
                g.manual_seed(int(seed) + 7919 * k)
            self._np_random, _ = gym.utils.seeding.np_random(seed)
        return self._np(self.env.reset()), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step with ``[N, action_dim]`` actions; returns gymnasium's five-tuple (time-outs are truncations)."""
        a = torch.as_tensor(np.asarray(actions, dtype=np.float32)).reshape(self.num_envs, -1)
        obs, reward, dones, extras = self.env.step(a)
        time_outs = extras["time_outs"]
        done = dones.cpu().numpy().astype(bool)
        infos: dict[str, Any] = {"amp_obs": self._np(extras["amp_obs"])}
        if "style_ids" in extras:
            infos["style_ids"] = extras["style_ids"].cpu().numpy().astype(np.int64)
        if done.any():
            infos["final_obs"] = self._np(extras["terminal_obs"])
            infos["_final_obs"] = done
            infos["final_info"] = {k: infos[k] for k in ("amp_obs", "style_ids") if k in infos}
            infos["_final_info"] = done
        truncated = time_outs.cpu().numpy().astype(bool)
        return self._np(obs), self._np(reward).astype(np.float64), done & ~truncated, truncated, infos

    def sample_reference_amp_obs(self, n: int) -> np.ndarray:
        """``[n, amp_obs_dim]`` reference AMP windows (the discriminator's real samples)."""
        return self._np(self.env.sample_reference_amp_obs(n))

    def sample_reference_amp_obs_styles(self, n: int) -> dict[int, np.ndarray]:
        """``{style: [n, amp_obs_dim]}`` reference windows of every style with data (one style: ``{0: ...}``)."""
        by_style = getattr(self.env, "sample_reference_amp_obs_styles", None)
        if by_style is None:
            return {0: self.sample_reference_amp_obs(n)}
        return {s: self._np(w) for s, w in by_style(n).items()}


def to_gymnasium(env: VecEnv, action_bound: float | None = None) -> GymVecEnv:
    """``env`` as a ``gymnasium.vector.VectorEnv``, AMP features in ``infos["amp_obs"]`` (:class:`GymVecEnv`)."""
    return GymVecEnv(env, action_bound)
