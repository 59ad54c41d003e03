"""Deterministic evaluation episodes of a character policy, from several clip phases and RSI states.

One episode starts at a reference state of a clip (its phase), runs the deterministic policy
for a fixed number of control steps with early termination off (a fall stays in the motion and
is flagged in :attr:`Episode.fallen`), and keeps the reference clip played from the same phase
over the same times. All episodes of one evaluation run side by side in one environment batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from ampkit import rotations as R
from ampkit.envs.character_env import CharacterEnv
from ampkit.errors import ConfigError
from ampkit.eval.dtw import pose_error_dtw
from ampkit.motion.library import MotionLibrary
from ampkit.rl.policy import ActorCritic
from ampkit.state import BodyState

#: Fewest frames a motion is judged on (jerk takes the third difference of positions).
MIN_FRAMES = 4


@dataclass
class Episode:
    """One deterministic episode; frame 0 is the reset state at the clip phase ``start_time``."""

    policy: BodyState
    """``[T]`` simulated states at times ``start_time + k / fps``."""
    reference: BodyState
    """``[T]`` reference states of the clip at the same times."""
    fallen: torch.Tensor
    """``[T]`` bool: a body that the clip keeps off the ground touched it at that frame (frame 0 is False)."""
    task_rewards: torch.Tensor
    """``[T - 1]`` task rewards of the steps."""
    amp_obs: torch.Tensor
    """``[T - 1, D]`` the policy's discriminator feature windows after each step."""
    task_speed: torch.Tensor
    """``[T - 1]`` centre-of-mass speed along the task's commanded direction (m/s; heading and location tasks)."""
    target_speed: torch.Tensor
    """``[T - 1]`` the task's target speed at each step (m/s; zeros for imitation)."""
    fps: float
    """Frames per second (the control rate)."""
    character: str
    """Character name."""
    clip: str
    """Name of the reference clip."""
    clip_id: int
    """Index of the clip in the environment's library."""
    start_time: float
    """Clip phase (s) the episode starts from."""
    clip_period: float | None
    """Cycle of the reference clip (s), or None where it does not loop."""
    clip_duration: float = math.inf
    """Length of the reference clip (s); past its end a clip that does not loop holds its last frame."""

    @property
    def clip_frames(self) -> int:
        """Frames with a reference to follow: all ``T`` for a looping clip, else those at or before the clip's end.

        Where a clip that does not loop ends first, its held last frame would make it stand for the rest of the
        episode (a 2 s clip's travel over a 10 s episode: a fifth of its speed). At least 1 (the start).
        """
        t = int(self.policy.root_pos.shape[0])
        if self.clip_period is not None or not math.isfinite(self.clip_duration):
            return t
        return max(1, min(t, math.floor((self.clip_duration - self.start_time) * self.fps + 1e-6) + 1))

    def within_clip(self) -> tuple[BodyState, BodyState]:
        """``(policy, reference)`` over the first :attr:`clip_frames` frames.

        At least :data:`MIN_FRAMES` (the motion numbers need them; ``evaluate_character`` leaves an episode with
        fewer within its clip out).
        """
        n = slice(0, max(MIN_FRAMES, self.clip_frames))
        return self.policy.index(n), self.reference.index(n)

    @property
    def fell(self) -> bool:
        """Whether the character fell at any frame."""
        return bool(self.fallen.any())


def start_times(
    durations: torch.Tensor, phases: int, rsi: int, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Clip ids and start phases of an evaluation: evenly spaced phases plus random (RSI) ones.

    Args:
        durations: ``[C]`` clip durations (s).
        phases: evenly spaced phases per clip, at ``k / phases`` of its duration (``k = 0``: the start).
        rsi: phases per clip drawn uniformly at random, as reference-state initialisation does.
        generator: the random draws' generator.

    Returns:
        ``(clip ids [C * (phases + rsi)], times [C * (phases + rsi)])``, clip-major.
    """
    if phases < 0 or rsi < 0 or phases + rsi == 0:
        raise ConfigError(f"need phases >= 0, rsi >= 0 and at least one episode, got phases={phases}, rsi={rsi}")
    ids, times = [], []
    for c, dur in enumerate(durations.tolist()):
        even = torch.arange(phases, dtype=torch.float64) / max(phases, 1) * dur
        rand = torch.rand(rsi, dtype=torch.float64, generator=generator) * dur
        times.append(torch.cat((even, rand)))
        ids.append(torch.full((phases + rsi,), c, dtype=torch.long))
    return torch.cat(ids), torch.cat(times)


def clip_velocity(lib: MotionLibrary, clips: torch.Tensor, times: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(direction [E, 2], speed [E])``: each clip's mean horizontal root velocity, as seen from ``times [E]``.

    A looping clip's over one loop from ``times``; another clip's over its whole length. A clip that does not
    travel (``speed`` 0) gets direction (1, 0).
    """
    dur = lib.clip_duration[clips].to(torch.float64)
    t0 = torch.where(lib.clip_loop[clips], times.to(torch.float64), torch.zeros_like(dur))
    way = (lib.sample(clips, t0 + dur).root_pos[:, :2] - lib.sample(clips, t0).root_pos[:, :2]).to(torch.float64)
    speed = way.norm(dim=-1)
    unit = torch.where(speed[:, None] > 0, way / speed.clamp_min(1e-12)[:, None], torch.tensor([1.0, 0.0]).double())
    return unit, speed / dur


def ask_clip_velocity(
    env: CharacterEnv, clips: torch.Tensor, times: torch.Tensor, obs: torch.Tensor, steps: int
) -> torch.Tensor:
    """Give environments just reset at ``clips``/``times`` their clip's mean velocity as heading goal.

    The speed is clipped to each environment's task range. Returns the observations with the new goal
    (``obs`` unchanged where the task is not ``heading``). ConfigError if the goals would change within
    ``steps`` control steps (build the environment with ``eval_env_for(..., goal="clip")``).
    """
    if env.task.cfg.name != "heading":
        return obs
    if (
        steps * env.dt / env.task.cfg.change_seconds > 1e-3
    ):  # expected goal changes in the episode: the clip's must hold
        raise ConfigError("goal 'clip': the environment's heading goals change (task.change_seconds="
                          f"{env.task.cfg.change_seconds:g}); build it with eval_env_for(..., "
                          "goal='clip')")  # fmt: skip
    way, speed = clip_velocity(env.lib, clips, times)
    b = env.task.speed_bounds if env.task.speed_bounds is not None else torch.tensor([env.task.cfg.speed_range])
    speed = torch.minimum(torch.maximum(speed, b[:, 0].double()), b[:, 1].double())
    return env.set_heading_goal(way.to(env.task.target_dir.dtype), speed.to(env.task.target_speed.dtype))


@torch.no_grad()
def run_episodes(
    policy: ActorCritic, env: CharacterEnv, clips: torch.Tensor, times: torch.Tensor, steps: int, goal: str = "task"
) -> list[Episode]:
    """Run the deterministic policy from reference states, one episode per environment.

    Args:
        policy: the actor-critic (its deterministic action is used).
        env: a character environment with ``num_envs == len(clips)``, early termination off and
            an episode limit above ``steps`` (so no environment resets during the run).
        clips: ``[E]`` clip ids.
        times: ``[E]`` start phases (s).
        steps: control steps per episode (``T = steps + 1`` frames).
        goal: heading tasks: ``task`` keeps the goals the environment draws; ``clip`` replaces each first goal
            with its clip's mean velocity (:func:`clip_velocity`; the speed clipped to the task's range). Hold
            it with an environment whose goals do not change (``eval_env_for(..., goal="clip")``).

    Returns:
        ``E`` episodes.
    """
    e = int(clips.shape[0])
    if env.num_envs != e:
        raise ConfigError(f"run_episodes: env has {env.num_envs} environments for {e} episodes")
    if env.max_episode_length <= steps:
        raise ConfigError(f"run_episodes: episode limit {env.max_episode_length} steps must exceed {steps}")
    obs = env.reset_at(clips, times)
    if goal == "clip":
        obs = ask_clip_velocity(env, clips, times, obs, steps)
    states = [env.state.as_dict()]
    fallen = [torch.zeros(e, dtype=torch.bool)]
    rewards, amp, along, target = [], [], [], []
    task = env.task
    for _ in range(steps):
        action, _, _ = policy.act(obs, deterministic=True)
        direction = task.target_dir.clone()
        if task.cfg.name == "location":  # the commanded direction points from the root to the target
            direction = torch.nn.functional.normalize(task.target_pos - env.state.root_pos[:, :2].float(), dim=-1)
        target.append(task.target_speed.clone())
        obs, r, dones, extras = env.step(action)
        along.append((direction * extras["com_vel"][:, :2]).sum(-1))
        states.append(env.state.as_dict())
        fallen.append(extras["fallen"] | dones)  # a reset (simulator failure) ends the motion: count it as a fall
        rewards.append(r)
        amp.append(extras["amp_obs"])
    k = torch.arange(steps + 1, dtype=torch.float64) * env.dt
    t = (times.to(torch.float64)[None, :] + k[:, None]).reshape(-1)  # [T * E], time-major
    ref = env.lib.sample(clips.repeat(steps + 1), t)
    stacked = {name: torch.stack([s[name] for s in states]) for name in states[0]}  # [T, E, ...]
    ref_d = {name: v.reshape(steps + 1, e, *v.shape[1:]) for name, v in ref.as_dict().items()}
    lib = env.lib
    periods = [float(lib.clip_duration[c]) if bool(lib.clip_loop[c]) else None for c in range(lib.num_clips)]
    fall, rew, feats = torch.stack(fallen), torch.stack(rewards), torch.stack(amp)
    speed, tspeed = torch.stack(along), torch.stack(target)
    return [
        Episode(
            policy=BodyState(**{n: v[:, i] for n, v in stacked.items()}),
            reference=BodyState(**{n: v[:, i] for n, v in ref_d.items()}),
            fallen=fall[:, i],
            task_rewards=rew[:, i],
            amp_obs=feats[:, i],
            task_speed=speed[:, i],
            target_speed=tspeed[:, i],
            fps=1.0 / env.dt,
            character=env.spec.name,
            clip=env.lib.clip_names[int(clips[i])],
            clip_id=int(clips[i]),
            start_time=float(times[i]),
            clip_period=periods[int(clips[i])],
            clip_duration=float(lib.clip_duration[int(clips[i])]),
        )  # fmt: skip
        for i in range(e)
    ]


def heading_local_positions(state: BodyState, heading_offset: tuple[float, ...]) -> np.ndarray:
    """Body positions relative to the root, in each frame's heading frame.

    The heading frame is the rotation about world z that turns the canonical root frame
    (``root_rot * heading_offset``) to face +x; positions are ``R_h^-1 (x_body - x_root)``.

    Args:
        state: ``[T]`` states.
        heading_offset: ``(w, x, y, z)`` rotation from the canonical frame to the root link frame.

    Returns:
        ``[T, nbody, 3]`` positions (m), float64.
    """
    off = torch.tensor(heading_offset, dtype=torch.float64).expand(len(state.root_rot), 4)
    q = R.quat_mul(state.root_rot.double(), off)
    inv = R.heading_quat_inv(q)  # [T, 4]
    rel = state.body_pos.double() - state.root_pos.double()[:, None]
    local = R.quat_rotate(inv[:, None].expand(*rel.shape[:-1], 4), rel)
    return local.numpy()


def pose_error(policy: BodyState, reference: BodyState, heading_offset: tuple[float, ...]) -> float:
    """DTW pose error (m, :func:`ampkit.eval.dtw.pose_error_dtw`) over the non-root bodies.

    Root-relative body positions are taken in each character's own heading frame, since an
    imitation policy has no goal heading: turning away from the clip's direction is not a pose
    error (and neither is travel: see :mod:`ampkit.eval.motion_metrics` for that).
    """
    return pose_error_dtw(
        heading_local_positions(policy, heading_offset), heading_local_positions(reference, heading_offset)
    )
