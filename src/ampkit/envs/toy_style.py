"""``toy-style``: a 2D point that must reach goals, with reference motion that wiggles on the way.

The agent sets its planar velocity each step (actions in the goal-aligned frame, up to
``max_speed``). The task rewards progress towards the current goal, capped at ``progress_cap``
m/s, so *how* it gets there is free: any speed above the cap and any path earns the same. The
reference motions show one particular way: a steady ``ref_speed`` with the direction swinging
``+-ref_swing`` about the travel direction on alternate steps (a zig-zag at the control rate).
Task reward alone has no reason to produce it; the discriminator does.

AMP frame features are the velocity expressed in the heading frame of the previous velocity
(the point's "facing"), ``f_t = R(-atan2(v_{t-1})) v_t`` (2 numbers), stacked over ``K`` frames.
The same function, :func:`frame_features`, makes them for the environment and the reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ampkit.errors import ConfigError
from ampkit.features import FeatureHistory


@dataclass(frozen=True)
class ToyStyleConfig:
    """Parameters of the toy style environment."""

    dt: float = 0.1
    """Control step in seconds."""
    max_episode_length: int = 100
    """Time limit in steps."""
    max_speed: float = 2.0
    """Speed at full action (per axis, goal frame)."""
    progress_cap: float = 0.6
    """Progress speed (m/s) that earns the full task reward of 1 per step."""
    goal_radius: float = 0.25
    """A goal closer than this is reached and replaced by a new one."""
    goal_distance: tuple[float, float] = (1.5, 3.0)
    """Range of distances at which new goals appear."""
    max_goal_distance: float = 6.0
    """The episode terminates (no bootstrap) if the agent strays this far from its goal."""
    ref_speed: float = 1.0
    """Speed of the reference motion."""
    ref_swing: float = math.pi / 4
    """Angle (rad) by which the reference direction swings either side of its travel direction."""
    history: int = 2
    """AMP window length ``K`` in frames."""

    def __post_init__(self) -> None:
        if self.dt <= 0:
            raise ConfigError(f"ToyStyleConfig.dt={self.dt} must be positive")
        if self.max_episode_length < 2:
            raise ConfigError("ToyStyleConfig.max_episode_length must be at least 2")
        if self.history < 1:
            raise ConfigError(f"ToyStyleConfig.history={self.history} must be at least 1 frame")
        if not 0 < self.goal_distance[0] <= self.goal_distance[1] < self.max_goal_distance:
            raise ConfigError("ToyStyleConfig.goal_distance must satisfy 0 < lo <= hi < max_goal_distance")


def _rot(v: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rotate ``[..., 2]`` vectors by ``[...]`` angles (counter-clockwise)."""
    c, s = torch.cos(angle), torch.sin(angle)
    return torch.stack((c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]), dim=-1)


def frame_features(v_prev: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``f = R(-atan2(v_prev)) v``, the velocity in the heading frame of the previous one: ``[..., 2] -> [..., 2]``."""
    return _rot(v, -torch.atan2(v_prev[..., 1], v_prev[..., 0]))


def reference_velocities(num_clips: int, length: int, cfg: ToyStyleConfig, generator: torch.Generator) -> torch.Tensor:
    """Reference clips ``[num_clips, length, 2]`` of world velocities (zig-zag at ``ref_speed``)."""
    heading = 2 * math.pi * torch.rand(num_clips, 1, generator=generator)
    heading = heading + torch.cumsum(0.05 * torch.randn(num_clips, length, generator=generator), dim=1)
    sign = torch.where(torch.rand(num_clips, 1, generator=generator) < 0.5, -1.0, 1.0)
    alt = sign * (-1.0) ** torch.arange(length, dtype=torch.float32)
    swing = cfg.ref_swing * (1.0 + 0.05 * torch.randn(num_clips, length, generator=generator))
    speed = cfg.ref_speed * (1.0 + 0.05 * torch.randn(num_clips, length, generator=generator))
    ang = heading + alt * swing
    return speed[..., None] * torch.stack((torch.cos(ang), torch.sin(ang)), dim=-1)


class ToyStyleEnv:
    """``N`` point agents reaching goals; implements :class:`ampkit.envs.vec_env.VecEnv`."""

    obs_dim = 5
    action_dim = 2

    def __init__(self, num_envs: int, seed: int = 0, cfg: ToyStyleConfig | None = None) -> None:
        """Create ``num_envs`` environments; ``seed`` fixes goals, resets and the reference clips."""
        self.cfg = cfg or ToyStyleConfig()
        self.num_envs = num_envs
        self.dt = self.cfg.dt
        self.max_episode_length = self.cfg.max_episode_length
        self.gen = torch.Generator().manual_seed(seed)
        self.ref = reference_velocities(1024, 32, self.cfg, self.gen)
        self.history = FeatureHistory(num_envs, self.cfg.history, 2)
        self.amp_obs_dim = 2 * self.cfg.history
        n = num_envs
        self.pos = torch.zeros(n, 2)
        self.goal = torch.zeros(n, 2)
        self.vel = torch.zeros(n, 2)
        self.vel_prev = torch.zeros(n, 2)
        self.steps = torch.zeros(n, dtype=torch.long)

    # --- reference -------------------------------------------------------------------------
    def state_dict(self) -> dict[str, torch.Tensor]:
        """Everything the next steps depend on (positions, goals, velocities, clocks, history, RNG): exact resume."""
        return {"pos": self.pos.clone(), "goal": self.goal.clone(), "vel": self.vel.clone(),
                "vel_prev": self.vel_prev.clone(), "steps": self.steps.clone(), "history": self.history.buf.clone(),
                "gen": self.gen.get_state()}  # fmt: skip

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`state_dict` output into an environment built with the same config and size."""
        if state["steps"].shape[0] != self.num_envs:
            raise ConfigError(f"env state holds {state['steps'].shape[0]} environments, this env has {self.num_envs}")
        for k in ("pos", "goal", "vel", "vel_prev", "steps"):
            setattr(self, k, state[k].clone())
        self.history.buf = state["history"].clone()
        self.gen.set_state(state["gen"])

    def _reference_frames(
        self, n: int, ref: torch.Tensor | None = None, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(windows [n, K, 2], v_prev [n, 2], v [n, 2])`` at random times of clips of ``ref`` (or ``self.ref``)."""
        ref = self.ref if ref is None else ref
        g = self.gen if generator is None else generator
        k = self.cfg.history
        clip = torch.randint(0, ref.shape[0], (n,), generator=g)
        t = torch.randint(k, ref.shape[1], (n,), generator=g)
        lags = torch.arange(k + 1)
        v = ref[clip[:, None], t[:, None] - lags]  # [n, K+1, 2], newest first
        frames = frame_features(v[:, 1:], v[:, :-1])  # [n, K, 2]
        return frames, v[:, 1], v[:, 0]

    def sample_reference_amp_obs(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``[n, 2K]`` reference feature windows."""
        return self._reference_frames(n, generator=generator)[0].reshape(n, -1)

    # --- episodes --------------------------------------------------------------------------
    def _new_goals(self, ids: torch.Tensor) -> None:
        lo, hi = self.cfg.goal_distance
        n = ids.shape[0]
        d = lo + (hi - lo) * torch.rand(n, generator=self.gen)
        a = 2 * math.pi * torch.rand(n, generator=self.gen)
        self.goal[ids] = self.pos[ids] + d[:, None] * torch.stack((torch.cos(a), torch.sin(a)), dim=-1)

    def _reset_ids(self, ids: torch.Tensor) -> None:
        """Reference-state initialisation: velocities and AMP history from a rotated reference frame."""
        n = ids.shape[0]
        if n == 0:
            return
        frames, v_prev, v = self._reference_frames(n)
        yaw = 2 * math.pi * torch.rand(n, generator=self.gen)
        self.pos[ids] = 0.0
        self.vel_prev[ids] = _rot(v_prev, yaw)
        self.vel[ids] = _rot(v, yaw)
        self.history.refill(ids, frames)
        self.steps[ids] = 0
        self._new_goals(ids)

    def _obs(self) -> torch.Tensor:
        g = self.goal - self.pos
        d = g.norm(dim=-1)
        to_goal = -torch.atan2(g[:, 1], g[:, 0])
        return torch.cat((d[:, None], _rot(self.vel, to_goal), _rot(self.vel_prev, to_goal)), dim=-1)

    def reset(self) -> torch.Tensor:
        """Reset all; episode clocks start staggered so time-outs do not all land on one step."""
        self._reset_ids(torch.arange(self.num_envs))
        self.steps = torch.randint(0, self.max_episode_length, (self.num_envs,), generator=self.gen)
        return self._obs()

    def reset_envs(self, ids: torch.Tensor) -> torch.Tensor:
        """Reset environments ``ids [n]`` now (as ``step`` resets finished ones); ``[n, obs_dim]`` observations."""
        self._reset_ids(ids)
        return self._obs()[ids]

    def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
        """Move, reward progress, replace reached goals, then reset finished episodes."""
        cfg = self.cfg
        g = self.goal - self.pos
        d_before = g.norm(dim=-1)
        v_goal = cfg.max_speed * actions.detach().clamp(-1.0, 1.0)
        v_new = _rot(v_goal, torch.atan2(g[:, 1], g[:, 0]))
        self.vel_prev, self.vel = self.vel, v_new
        self.pos = self.pos + cfg.dt * v_new
        d_after = (self.goal - self.pos).norm(dim=-1)
        reward = ((d_before - d_after) / (cfg.dt * cfg.progress_cap)).clamp(-1.0, 1.0)
        self.history.push(frame_features(self.vel_prev, self.vel))
        reached = torch.nonzero(d_after < cfg.goal_radius).squeeze(-1)
        self._new_goals(reached)
        self.steps += 1
        terminated = (self.goal - self.pos).norm(dim=-1) > cfg.max_goal_distance
        time_outs = (self.steps >= self.max_episode_length) & ~terminated
        dones = terminated | time_outs
        extras = {"amp_obs": self.history.window(), "terminal_obs": self._obs(), "time_outs": time_outs}
        self._reset_ids(torch.nonzero(dones).squeeze(-1))
        return self._obs(), reward, dones, extras
