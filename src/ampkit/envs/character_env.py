"""One physics AMP environment for any character: BatchSim + MotionLibrary + a task.

Per control step: PD targets ``offset + action_scale * a`` (exp map per ball joint, angle per
hinge) go to :class:`ampkit.sim.BatchSim`; the new state gives the AMP frame
(:func:`ampkit.features.amp_features`, pushed into a K-frame history), the policy observation
(the same local frame features plus the task's goal features in the heading frame) and the
task reward (a pure kernel of :mod:`ampkit.envs.tasks`). Episodes end at a fall, a
contact with the ground of a body that the clip itself keeps off it
(:func:`ampkit.sim.ground.clip_ground_bodies`; per clip, off for rolls and get-ups), when the
simulation blows up, or at the time limit. Finished
environments are re-initialised inside ``step`` *after* the terminal AMP window and observation
are taken: with probability ``rsi_prob`` from a random time of a random clip (reference-state
initialisation), otherwise from the clip's start, and their AMP history is refilled from the
reference at that time. No Python loop over envs.

With ``safety`` set, the simulator reports torques and foot contacts (``BatchSim(readouts=True)``)
and the weighted safety penalties of :mod:`ampkit.envs.safety` are added to the task reward (so
the trainer's ``w_task`` scales them too); every term's mean over the envs is in ``extras`` as
``safety/<term>`` (the raw penalty) and ``safety/reward`` (their weighted, negative sum). With a
heading or location task, ``extras["task/speed_along"]`` is the mean speed towards the goals and
``extras["task/target_speed"]`` the mean target speed of the same step (m/s); ``extras["speed_along"]``
and ``extras["target_speed"]`` are the same per environment, ``[N]``.
:meth:`CharacterEnv.set_curriculum_range` lets a curriculum widen the task's speed or location
range, or a randomisation range, for the draws that follow.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import torch

from ampkit import rotations as R
from ampkit.envs.adaptive_starts import AdaptiveStarts
from ampkit.envs.character_config import CharacterEnvConfig
from ampkit.envs.curriculum import check_target
from ampkit.envs.randomization import (
    ActionDelay,
    RandomizedParameters,
    Range,
    add_observation_noise,
    push_velocity,
    resample,
    sample_parameters,
)
from ampkit.envs.safety import (
    SafetyRewardConfig,
    action_rate_penalty,
    foot_clearance_penalty,
    foot_impact_penalty,
    safety_reward,
    stumble_penalty,
    torque_penalty,
)
from ampkit.envs.tasks import Task
from ampkit.errors import ConfigError
from ampkit.features import FeatureHistory, amp_feature_dim, amp_features, library_windows
from ampkit.motion.library import MotionLibrary
from ampkit.sim import BatchSim
from ampkit.sim.batch_sim import SimReadouts
from ampkit.sim.ground import clip_ground_bodies
from ampkit.sim.randomize import apply_randomization
from ampkit.state import BodyState

_TASK_SEED, _RAND_SEED = 7919, 104729  # offsets from the env's seed of its task's and randomisation's generators


def make_sim(c: CharacterEnvConfig, num_envs: int) -> Any:
    """The physics of ``num_envs`` environments: a BatchSim, or a WarpSim whose results come to the CPU."""
    if c.physics == "cpu":
        return BatchSim(c.character, num_envs, c.control_hz, c.sim_hz, c.threads, readouts=c.safety is not None)
    from ampkit.sim.warp_sim import WarpSim

    device = c.physics.partition(":")[2] or "cuda"
    return WarpSim(c.character, num_envs, c.control_hz, c.sim_hz, device=device, out_device="cpu")


class CharacterEnv:
    """``N`` simulated characters; implements :class:`ampkit.envs.vec_env.VecEnv`."""

    def __init__(self, num_envs: int, seed: int = 0, cfg: CharacterEnvConfig | None = None) -> None:
        """Build the simulator and the motion library, then reset every environment."""
        self.cfg = cfg or CharacterEnvConfig()
        c = self.cfg
        self.num_envs = int(num_envs)
        self.lib = MotionLibrary(list(c.clips), c.clip_weights, velocity=c.reference_velocity, character=c.character)
        self.sim = make_sim(c, self.num_envs)
        self.spec = self.sim.spec
        self.dt = 1.0 / c.control_hz
        self.max_episode_length = max(1, round(c.max_episode_seconds * c.control_hz))
        self.frame_dim = amp_feature_dim(self.spec)
        self.task = Task(c.task, self.num_envs, self.dt, torch.Generator().manual_seed(seed + _TASK_SEED))
        self.obs_dim = self.frame_dim + c.task.obs_dim
        self.action_dim = self.sim.num_dof
        self.amp_obs_dim = c.history * self.frame_dim
        self.gen = torch.Generator().manual_seed(seed)
        self.action_offset = (
            self.lib.dof_pos.mean(dim=0) if c.action_offset == "reference_mean" else torch.zeros(self.action_dim)
        )
        self.clip_terminates = torch.tensor(c.termination_flags())
        self.starts = None
        if c.adaptive_starts is not None:
            self.starts = AdaptiveStarts(self.lib.clip_duration, self.lib.clip_loop, c.adaptive_starts)
        self.ground_ok = clip_ground_bodies(self.sim, self.lib.clips, c.ground_margin)
        self._heading_offset = torch.tensor(self.spec.heading_offset, dtype=torch.float32)
        n = self.num_envs
        self.history = FeatureHistory(n, c.history, self.frame_dim)
        self.steps = torch.zeros(n, dtype=torch.long)
        self.clip_ids = torch.zeros(n, dtype=torch.long)
        self.start_time = torch.zeros(n, dtype=torch.float64)
        self.com_prev = torch.zeros(n, 3)
        self.state = self.sim.get_state()
        self.prev_actions = torch.zeros(n, self.action_dim)
        self.prev_foot_force = torch.zeros(n, len(self.spec.foot_bodies))
        self.rand: RandomizedParameters | None = None
        self.delay: ActionDelay | None = None
        if c.randomization is not None:
            self.rand_gen = torch.Generator()
            self._draw_randomization(seed)
            if c.randomization.action_delay[1] > 0:
                self.delay = ActionDelay(n, self.action_dim, c.randomization.action_delay[1])

    # --- reference -------------------------------------------------------------------------
    def sample_reference_amp_obs(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``[n, K * F]`` reference windows at uniform random times of clips drawn by weight.

        ``generator`` is the random source (default: the environment's own).
        """
        g = self.gen if generator is None else generator
        clips = self.lib.sample_clips(n, g)
        times = self.lib.sample_times(clips, g)
        return self.windows(clips, times).reshape(n, -1)

    def windows(self, clips: torch.Tensor, times: torch.Tensor) -> torch.Tensor:
        """``[n, K, F]`` reference windows ending at ``times [n]`` (s) of ``clips [n]``, as this env's features."""
        return library_windows(self.lib, self.spec, clips, times, self.cfg.history, self.dt, self.cfg.global_obs)

    # --- helpers ---------------------------------------------------------------------------
    def com(self) -> torch.Tensor:
        """``[N, 3]`` whole-body centre of mass (MuJoCo's subtree COM of the root)."""
        return self.sim.com()

    def heading(self, state: BodyState) -> torch.Tensor:
        """``[N]`` facing angle about z (radians) of the character's canonical root frame."""
        q = R.quat_mul(state.root_rot, self._heading_offset.expand(state.batch_size, 4))
        return R.heading_angle(q)

    def _obs(self, state: BodyState, frame: torch.Tensor) -> torch.Tensor:
        goal = self.task.observation(state.root_pos[:, :2], self.heading(state))
        obs = torch.cat((frame, goal), dim=-1)
        r = self.cfg.randomization
        return obs if r is None else add_observation_noise(obs, r.obs_noise_std, self.rand_gen)

    def targets(self, actions: torch.Tensor) -> torch.Tensor:
        """``[N, ndof]`` PD targets of ``[N, ndof]`` actions."""
        return self.action_offset + self.cfg.action_scale * self.clamped(actions)

    def clamped(self, actions: torch.Tensor) -> torch.Tensor:
        """``[N, ndof]`` actions as the environment applies them: detached, float, within ``action_clip``."""
        return actions.detach().float().clamp(-self.cfg.action_clip, self.cfg.action_clip)

    # --- episodes --------------------------------------------------------------------------
    def reset_to(self, ids: torch.Tensor, clips: torch.Tensor, times: torch.Tensor) -> None:
        """Put environments ``ids [n]`` at reference clips ``[n]`` and times ``[n]`` (s), history refilled."""
        if ids.numel() == 0:
            return
        ref = self.lib.sample(clips, times)
        self.sim.set_state(ref, ids)
        self.history.refill(ids, self.windows(clips, times))
        self.steps[ids] = 0
        self.clip_ids[ids] = clips
        self.start_time[ids] = times.to(torch.float64)
        self.com_prev[ids] = self.com()[ids]
        self.task.reset(ids, ref.root_pos[:, :2], self.heading(ref), ref.root_lin_vel[:, :2].norm(dim=-1))
        if self.cfg.safety is not None:  # no previous action yet; the contact force at the reset state
            self.prev_actions[ids] = 0.0
            self.prev_foot_force[ids] = self.sim.readouts(ids).foot_normal_force
        if self.delay is not None:  # no delayed action of the episode before (an evaluation's too)
            self.delay.reset(ids)

    def _reset_ids(self, ids: torch.Tensor) -> None:
        n = ids.numel()
        if n == 0:
            return
        clips = self.lib.sample_clips(n, self.gen)
        times = (
            self.lib.sample_times(clips, self.gen) if self.starts is None else self.starts.sample_times(clips, self.gen)
        )
        rsi = torch.rand(n, generator=self.gen) < self.cfg.rsi_prob
        if self.rand is not None and self.cfg.randomization is not None:
            resample(self.rand, self.cfg.randomization, ids, self.rand_gen)
            apply_randomization(self.sim, self.rand, ids.numpy())
        self.reset_to(ids, clips, torch.where(rsi, times, torch.zeros_like(times)))

    def _refresh(self, ids: torch.Tensor, obs: torch.Tensor) -> None:
        """Re-read the state of reset environments and rewrite their observations.

        The observation is built for the full batch and then indexed: the task's goal features
        (heading, location) are kept for all ``N`` environments, not for the subset.
        """
        if ids.numel() == 0:
            return
        fresh = self.sim.get_state(ids)
        for k, v in fresh.as_dict().items():
            getattr(self.state, k)[ids] = v
        obs[ids] = self._obs(self.state, amp_features(self.state, self.spec, self.cfg.global_obs))[ids]

    def reset(self) -> torch.Tensor:
        """Reset every environment (RSI with probability ``rsi_prob``); ``[N, obs_dim]`` observations."""
        self._reset_ids(torch.arange(self.num_envs))
        self.state = self.sim.get_state()
        return self._obs(self.state, amp_features(self.state, self.spec, self.cfg.global_obs))

    def reset_envs(self, ids: torch.Tensor) -> torch.Tensor:
        """Reset environments ``ids [n]`` now (as ``step`` resets finished ones); ``[n, obs_dim]`` observations."""
        self._reset_ids(ids)
        obs = torch.zeros(self.num_envs, self.obs_dim)
        self._refresh(ids, obs)
        return obs[ids]

    def reset_at(self, clips: torch.Tensor, times: torch.Tensor) -> torch.Tensor:
        """Reset every environment to reference clips ``[N]`` at times ``[N]``; ``[N, obs_dim]`` observations."""
        self.reset_to(torch.arange(self.num_envs), clips.long(), times.to(torch.float64))
        self.state = self.sim.get_state()
        return self._obs(self.state, amp_features(self.state, self.spec, self.cfg.global_obs))

    def set_heading_goal(self, direction: torch.Tensor, speed: torch.Tensor) -> torch.Tensor:
        """Give every environment the heading goal ``direction [N, 2]`` (unit, world plane) at ``speed [N]`` m/s now.

        Returns the observations ``[N, obs_dim]`` with the new goal (the current state's). ConfigError
        unless the task is ``heading``.
        """
        if self.cfg.task.name != "heading":
            raise ConfigError(
                f"a heading goal needs task.name='heading'; this environment's task is {self.cfg.task.name!r}"
            )
        self.task.target_dir.copy_(direction)
        self.task.target_speed.copy_(speed)
        return self._obs(self.state, amp_features(self.state, self.spec, self.cfg.global_obs))

    def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
        """PD step, AMP frame, task reward, termination; finished environments are reset last."""
        targets = self.targets(actions)
        if self.delay is not None and self.rand is not None:
            targets = self.delay.push(targets - self.action_offset, self.rand.action_delay) + self.action_offset
        self._push()
        res = self.sim.step(targets)
        state = res.state
        com = self.com()
        com_vel = (com - self.com_prev) / self.dt
        self.com_prev = com
        frame = amp_features(state, self.spec, self.cfg.global_obs)
        self.history.push(frame)
        root_xy = state.root_pos[:, :2]
        reward = self.task.reward(root_xy, com_vel[:, :2])
        along = self.task.speed_along(root_xy, com_vel[:, :2]) if self.cfg.task.name != "imitate" else None
        asked = self.task.target_speed.clone()  # this step's, before the update draws new goals
        self.task.update(root_xy, self.heading(state))
        self.steps += 1
        may_touch, ends = self.fall_rules()
        fallen = (res.body_contact & ~may_touch).any(dim=1)
        fell = fallen & ends
        terminated = fell | res.failed
        time_outs = (self.steps >= self.max_episode_length) & ~terminated
        dones = terminated | time_outs
        obs = self._obs(state, frame)
        extras = {
            "amp_obs": self.history.window(),
            "terminal_obs": obs.clone(),
            "time_outs": time_outs,
            "fallen": fallen,
            "terminated": terminated,
            "sim_failed": res.failed,
            "com_vel": com_vel,
        }
        if along is not None:  # logged per step: how fast the character moves towards its goals, and is asked to
            extras["task/speed_along"] = along.mean()
            extras["task/target_speed"] = asked.mean()
            extras["speed_along"], extras["target_speed"] = along, asked
        if self.cfg.safety is not None:
            reward = reward + self._safety(actions, res.readouts, extras)
        self.state = state
        ids = torch.nonzero(dones).squeeze(-1)
        if self.starts is not None:
            self.starts.record(self.clip_ids[ids], self.start_time[ids], fell[ids])
        self._reset_ids(ids)
        self._refresh(ids, obs)
        return obs, reward, dones, extras

    def safety_terms(self, actions: torch.Tensor, readouts: SimReadouts) -> dict[str, torch.Tensor]:
        """``{term: [N]}`` raw safety penalties of one step (before weighting), from this step's read-outs.

        The action rate compares the clamped policy actions with the previous step's (zero after
        a reset); the foot impact compares the feet's normal forces with the previous step's (the
        reset state's after a reset).
        """
        s = self.cfg.safety or SafetyRewardConfig()
        return {
            "torque": torque_penalty(readouts.joint_torque),
            "action_rate": action_rate_penalty(self.clamped(actions), self.prev_actions),
            "foot_impact": foot_impact_penalty(readouts.foot_normal_force, self.prev_foot_force),
            "stumble": stumble_penalty(readouts.foot_force, s.stumble_ratio),
            "foot_clearance": foot_clearance_penalty(readouts.foot_height, readouts.foot_speed, s.clearance_height),
        }

    def _safety(
        self, actions: torch.Tensor, readouts: SimReadouts | None, extras: dict[str, torch.Tensor]
    ) -> torch.Tensor:
        """``[N]`` weighted safety reward (<= 0); logs each term's mean into ``extras``; remembers this step."""
        assert readouts is not None and self.cfg.safety is not None
        terms = self.safety_terms(actions, readouts)
        reward, _ = safety_reward(terms, self.cfg.safety)
        extras.update({f"safety/{k}": v.mean() for k, v in terms.items()})
        extras["safety/reward"] = reward.mean()
        self.prev_actions = self.clamped(actions)
        self.prev_foot_force = readouts.foot_normal_force.clone()
        return reward

    # --- curriculum ------------------------------------------------------------------------
    def set_curriculum_range(self, target: str, value: Range) -> None:
        """Make the draws that follow use range ``value`` for ``target`` (one of ``CURRICULUM_TARGETS``).

        Goals and randomised parameters already drawn stay until their next draw (the next goal
        change or reset). Raises ConfigError for an unknown target or a randomisation range
        that this environment's config does not randomise.
        """
        check_target(target, self.cfg.task.name, self.cfg.randomization)
        head, _, name = target.partition(".")
        if head == "task":
            update: dict[str, Any] = {name: (value.low, value.high)}
            task = dataclasses.replace(self.cfg.task, **update)
            self.cfg = dataclasses.replace(self.cfg, task=task)
            self.task.cfg = task
            return
        rand = self.cfg.randomization
        assert rand is not None  # check_target
        widened: dict[str, Any] = {name: value}
        self.cfg = dataclasses.replace(self.cfg, randomization=dataclasses.replace(rand, **widened))

    def _push(self) -> None:
        """Random shoves: add a horizontal root velocity to envs whose push time has come."""
        r = self.cfg.randomization
        if r is None or r.push_interval_s is None or self.rand is None or self.rand.push_phase is None:
            return
        period = max(1, round(r.push_interval_s / self.dt))
        phase = (self.rand.push_phase / self.dt).round().long()
        due = torch.nonzero((self.steps + phase) % period == period - 1).squeeze(-1)
        if due.numel():
            s = self.sim.get_state(due)
            s.root_lin_vel += push_velocity(r, int(due.numel()), self.rand_gen).to(s.root_lin_vel.dtype)
            self.sim.set_root_state(s, due.numpy())

    def fall_rules(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``([N, nbody] bodies that may touch the floor, [N] whether a fall ends the episode)``: each env's clip's."""
        return self.ground_ok[self.clip_ids], self.clip_terminates[self.clip_ids]

    def reseed(self, seed: int) -> None:
        """Draw resets, goals and randomisation from ``seed`` again (each evaluation alike, resumed or not).

        The randomisation parameters of every env are drawn again too (as at construction with ``seed``): a
        reset since (an evaluation's fall) redraws its env's, and a reused evaluation environment must not keep
        them where a rebuilt one would not.
        """
        self.gen.manual_seed(seed)
        self.task.gen.manual_seed(seed + _TASK_SEED)
        if self.rand is not None:
            self._draw_randomization(seed)

    def _draw_randomization(self, seed: int) -> None:
        """Every env's randomisation parameters drawn from ``seed`` (its generator reseeded) and applied."""
        assert self.cfg.randomization is not None
        self.rand_gen.manual_seed(seed + _RAND_SEED)
        self.rand = sample_parameters(self.cfg.randomization, self.num_envs, self.spec.skeleton().num_bodies,
                                      self.rand_gen)  # fmt: skip
        apply_randomization(self.sim, self.rand)

    # --- exact resume ----------------------------------------------------------------------

    def state_dict(self) -> dict[str, torch.Tensor]:
        """Everything that the next steps depend on: MuJoCo state, buffers, goals and RNG states."""
        out = {f"sim_{k}": v for k, v in self.sim.state_dict().items()}
        out.update(
            history=self.history.buf.clone(), steps=self.steps.clone(), clip_ids=self.clip_ids.clone(),
            start_time=self.start_time.clone(), com_prev=self.com_prev.clone(),
            gen=self.gen.get_state(), task_gen=self.task.gen.get_state(),
        )  # fmt: skip
        out.update({f"task_{k}": v.clone() for k, v in self.task.state_dict().items()})
        if self.rand is not None:
            out["rand_gen"] = self.rand_gen.get_state()
            out.update({f"rand_{k}": v.clone() for k, v in vars(self.rand).items() if v is not None})
        if self.starts is not None:
            out.update({f"starts_{k}": v for k, v in self.starts.state_dict().items()})
        if self.delay is not None:
            out["delay_buffer"], out["delay_head"] = self.delay.buffer.clone(), torch.tensor(self.delay.head)
        if self.cfg.safety is not None:
            out["prev_actions"], out["prev_foot_force"] = self.prev_actions.clone(), self.prev_foot_force.clone()
        return out

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`state_dict` output into an environment built with the same config and size."""
        if state["steps"].shape[0] != self.num_envs:
            raise ConfigError(f"env state holds {state['steps'].shape[0]} environments, this env has {self.num_envs}")
        self.sim.load_state_dict({k[4:]: v for k, v in state.items() if k.startswith("sim_")})
        self.history.buf = state["history"].clone()
        self.steps = state["steps"].clone()
        self.clip_ids = state["clip_ids"].clone()
        self.start_time = state["start_time"].clone()
        self.com_prev = state["com_prev"].clone()
        self.gen.set_state(state["gen"])
        self.task.gen.set_state(state["task_gen"])
        self.task.load_state_dict({k[5:]: v for k, v in state.items() if k.startswith("task_") and k != "task_gen"})
        if self.rand is not None:
            self.rand_gen.set_state(state["rand_gen"])
            for k in vars(self.rand):
                if f"rand_{k}" in state:
                    setattr(self.rand, k, state[f"rand_{k}"].clone())
            apply_randomization(self.sim, self.rand)
        if self.starts is not None:
            self.starts.load_state_dict({k[7:]: v for k, v in state.items() if k.startswith("starts_")})
        if self.delay is not None:
            self.delay.buffer, self.delay.head = state["delay_buffer"].clone(), int(state["delay_head"])
        if self.cfg.safety is not None:
            self.prev_actions = state["prev_actions"].clone()
            self.prev_foot_force = state["prev_foot_force"].clone()
        self.state = self.sim.get_state()
