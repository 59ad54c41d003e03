"""Held heading goals: how fast a commanded style goes along a goal that does not change.

A style with data is judged on its clip's own velocity (``EvalConfig.goal="clip"``); a data-free style has
no clip, so its counterpart is a goal held straight ahead of the start at each of a few target speeds.
Starts are reference states spread over the commanded style's own clips and their phases (all clips for a
data-free style: where that style's episodes begin in training), the command is forced for the whole
episode, goals do not change and commands do not switch (build the environment with
:func:`ampkit.train.rollout.eval_env_for` and ``goal="clip"``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch

#: Frames slower than this (m/s) leave the direction error out: a character standing has no direction.
MIN_SPEED = 0.1


def held_goal_summary(
    velocity: torch.Tensor,
    direction: torch.Tensor,
    target: torch.Tensor,
    fallen: torch.Tensor,
    settle: int,
) -> dict[str, Any]:
    """Speed along held goals over their target speeds, and how far the motion points off them.

    Args:
        velocity: ``[T, E, 2]`` horizontal centre-of-mass velocity (m/s) per step.
        direction: ``[E, 2]`` unit goal directions.
        target: ``[E]`` goal speeds (m/s, > 0).
        fallen: ``[E]`` whether the environment fell during the episode.
        settle: steps left out at the start (time to turn and speed up); ``T > settle``.

    Returns:
        ``held_speeds`` (the distinct target speeds, ascending), ``held_speed_ratio_by_speed`` (per target speed,
        the mean over its environments of the mean velocity along the goal after ``settle`` over the target),
        ``held_speed_ratio`` and ``held_speed_ratio_std`` (over all environments), ``held_direction_error_deg``
        (mean absolute angle between velocity and goal over the settled frames faster than :data:`MIN_SPEED`;
        nan where there are none) and ``held_fall_rate`` (the fraction of environments that fell).
    """
    if velocity.shape[0] <= settle:
        raise ValueError(f"held goals: {velocity.shape[0]} steps leave nothing after settle={settle}")
    v = velocity[settle:].double()  # [T', E, 2]
    d = direction.double()[None].expand_as(v)
    along = (d * v).sum(-1)  # [T', E] speed along each goal
    ratio = along.mean(0) / target.double()  # [E]
    speeds = sorted({round(float(x), 6) for x in target})
    by_speed = [float(ratio[(target.double() - x).abs() < 1e-6].mean()) for x in speeds]
    angle = torch.atan2(d[..., 0] * v[..., 1] - d[..., 1] * v[..., 0], along).abs()
    moving = v.norm(dim=-1) > MIN_SPEED
    error = math.degrees(float(angle[moving].mean())) if bool(moving.any()) else float("nan")
    return {
        "held_speeds": speeds,
        "held_speed_ratio_by_speed": by_speed,
        "held_speed_ratio": float(ratio.mean()),
        "held_speed_ratio_std": float(ratio.std(unbiased=False)),
        "held_direction_error_deg": error,
        "held_fall_rate": float(fallen.double().mean()),
    }


@torch.no_grad()
def held_goal_speeds(
    policy: Any,
    env: Any,
    style: int,
    speeds: Sequence[float],
    seconds: float = 6.0,
    settle_seconds: float = 2.0,
    deterministic: bool = True,
) -> dict[str, Any]:
    """Run the (deterministic) policy under command ``style`` with a held goal straight ahead of each start.

    Args:
        policy: an actor-critic with ``act(obs, deterministic=True)``.
        env: a multi-style character environment whose goals and commands do not change by themselves
            (:func:`ampkit.train.rollout.eval_env_for` with ``goal="clip"``); its ``num_envs`` episodes start at
            the style's ``C`` clips in turn (those its training episodes start on: ``env.style_weights``; all
            clips for a data-free style; until 2026-12-25 all clips for every style, so a jump was asked for
            from walk and run states), at phases spread over each clip, and environment ``i`` (clip ``i % C``,
            phase ``i // C``) is asked for ``speeds[(i // C) % len(speeds)]``, so that every speed starts from
            every clip. The command is left free again afterwards.
        style: the commanded style's index.
        speeds: target speeds (m/s, > 0).
        seconds: episode length.
        settle_seconds: left out of the measure at the start (time to turn and speed up).
        deterministic: the policy's mean action (as every evaluation here); False: sampled as in training.

    Returns:
        :func:`held_goal_summary` of the episodes.
    """
    if not speeds or min(speeds) <= 0:
        raise ValueError(f"held goals: target speeds {list(speeds)} must be positive")
    n, lib = env.num_envs, env.lib
    weights = getattr(env, "style_weights", None)
    own = torch.nonzero(weights[style] > 0).squeeze(-1) if weights is not None else torch.arange(lib.num_clips)
    k = len(own)
    clips = own[torch.arange(n) % k]
    phase = (torch.arange(n) // k).double() / max(1, math.ceil(n / k))
    times = phase * lib.clip_duration[clips].double()
    env.force_style(style)
    env.reset_at(clips, times)
    facing = env.heading(env.state).double()
    direction = torch.stack((torch.cos(facing), torch.sin(facing)), dim=-1)
    target = torch.tensor([speeds[(i // k) % len(speeds)] for i in range(n)], dtype=torch.float64)
    obs = env.set_heading_goal(direction.to(env.task.target_dir.dtype), target.to(env.task.target_speed.dtype))
    steps, settle = round(seconds / env.dt), round(settle_seconds / env.dt)
    velocity = []
    fallen = torch.zeros(n, dtype=torch.bool)
    for _ in range(steps):
        obs, _, dones, extras = env.step(policy.act(obs, deterministic=deterministic)[0])
        velocity.append(extras["com_vel"][:, :2].double())
        fallen |= extras["fallen"] | dones
    env.force_style(None)
    return held_goal_summary(torch.stack(velocity), direction, target, fallen, settle)
