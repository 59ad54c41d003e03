"""What a task's normalised return means: the scores of a point that stands still and of one that obeys.

A normalised task return (the mean per-step task reward, 0 to 1) is read against two scripted movers
driven through the environment's own :class:`~ampkit.envs.tasks.Task` (its goal draws, redraws and
reward), with no character: one that stands still, and one that moves straight at the commanded speed,
turning at once (towards the heading, or towards the target location; it never overshoots, and
reaching a location redraws it as in the environment). The second is the best a controller that only
obeys the commanded velocity can score; a trained character between the two has learned part of the
task. Neither depends on physics, so both are exact for the task's draws.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ampkit.envs.tasks import Task, TaskConfig
from ampkit.errors import ConfigError


@dataclass(frozen=True)
class TaskBounds:
    """Mean per-step task reward of the two scripted movers."""

    standing: float
    """The mover that never moves."""
    obeying: float
    """The mover at the commanded speed along the commanded direction (heading) or towards the target."""

    def progress(self, ret: float) -> float:
        """``(ret - standing) / (obeying - standing)``: 0 is no better than standing still, 1 obeys."""
        return (ret - self.standing) / (self.obeying - self.standing)


def scripted_return(
    cfg: TaskConfig, speed_factor: float, num_envs: int = 512, steps: int = 300, dt: float = 1.0 / 30.0, seed: int = 0
) -> float:
    """Mean per-step task reward of point movers at ``speed_factor`` times each goal's target speed.

    Every mover starts at the origin facing +x and moves each step by ``speed_factor * v* * dt`` along
    the goal's direction (heading) or towards the target (location, at most the distance left), then
    is rewarded as the environment rewards it (its velocity is the step's displacement over ``dt``) and
    the task redraws goals as it does in an episode.

    Args:
        cfg: the task (``heading`` or ``location``).
        speed_factor: 0 stands still, 1 obeys.
        num_envs: movers (episodes), each of ``steps`` control steps of ``dt`` s.
        steps: episode length in control steps (300: the humanoid's 10 s at 30 Hz).
        dt: control step, s.
        seed: seeds the task's goal draws.

    Returns:
        The mean of the ``[steps, num_envs]`` rewards.
    """
    if cfg.name not in ("heading", "location"):
        raise ConfigError(f"task bounds need task.name 'heading' or 'location', got {cfg.name!r}")
    task = Task(cfg, num_envs, dt, torch.Generator().manual_seed(seed))
    pos = torch.zeros(num_envs, 2)
    facing = torch.zeros(num_envs)
    task.reset(torch.arange(num_envs), pos, facing)
    total = 0.0
    for _ in range(steps):
        if cfg.name == "heading":
            direction, room = task.target_dir, torch.full((num_envs,), float("inf"))
        else:
            delta = task.target_pos - pos
            room = delta.norm(dim=-1)
            direction = delta / room.clamp(min=1e-9)[:, None]
        step = torch.minimum(speed_factor * task.target_speed * dt, room)
        vel = direction * (step / dt)[:, None]
        pos = pos + direction * step[:, None]
        total += float(task.reward(pos, vel).sum())
        facing = torch.where(step > 0, torch.atan2(direction[:, 1], direction[:, 0]), facing)
        task.update(pos, facing)
    return total / (steps * num_envs)


def task_bounds(cfg: TaskConfig, num_envs: int = 512, steps: int = 300, dt: float = 1.0 / 30.0) -> TaskBounds:
    """The standing and obeying movers' mean per-step task rewards for ``cfg`` (see :func:`scripted_return`)."""
    return TaskBounds(scripted_return(cfg, 0.0, num_envs, steps, dt), scripted_return(cfg, 1.0, num_envs, steps, dt))
