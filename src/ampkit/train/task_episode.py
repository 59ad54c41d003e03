"""A heading run's scripted episode: the goal changes direction and speed on a schedule.

Used by ``ampkit render RUN --targets 0:0:1,4:90:1`` and the task benchmark's videos: one
deterministic episode from the first clip's start in which the heading goal is set by hand at the
scheduled times (the environment's own random redraws are switched off), recording the states, the
goal of every step and the centre-of-mass velocity the character reached.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit.errors import ConfigError
from ampkit.rl.policy import ActorCritic
from ampkit.state import BodyState
from ampkit.train.config import TrainConfig
from ampkit.train.rollout import character_config, character_env_for

#: A direction change every 4 s: ahead, left, and back right at a higher speed.
DEFAULT_TARGETS = "0:0:1.0,4:90:1.0,8:-45:1.3"


@dataclass(frozen=True)
class HeadingTarget:
    """One goal of a schedule."""

    at: float
    """Seconds into the episode from which the goal holds."""
    direction: float
    """World direction in degrees about z (0: +x, 90: +y)."""
    speed: float
    """Target speed in m/s."""


def parse_targets(text: str, option: str = "--targets") -> tuple[HeadingTarget, ...]:
    """``"T:DEG:SPEED,..."`` as goals: the first at 0 s, times increasing, speeds >= 0 (else ConfigError).

    The error names ``option`` and the format.
    """
    out: list[HeadingTarget] = []
    for item in text.split(","):
        parts = item.strip().split(":")
        try:
            at, deg, speed = (float(p) for p in parts)
        except ValueError:
            raise ConfigError(f"{option} {text!r}: {item.strip()!r} is not SECONDS:DEGREES:SPEED "
                              f"(e.g. {DEFAULT_TARGETS})") from None  # fmt: skip
        if not all(math.isfinite(v) for v in (at, deg, speed)) or speed < 0:
            raise ConfigError(f"{option} {text!r}: {item.strip()!r} needs finite numbers and a speed >= 0 m/s")
        out.append(HeadingTarget(at, deg, speed))
    if out[0].at != 0:
        raise ConfigError(f"{option} {text!r}: the first goal must start at 0 s, not {out[0].at:g}")
    if any(b.at <= a.at for a, b in zip(out, out[1:], strict=False)):
        raise ConfigError(f"{option} {text!r}: the times must increase")
    return tuple(out)


@dataclass
class HeadingEpisode:
    """A scripted heading episode, ``T`` frames at ``fps`` (frame 0: the reset state)."""

    states: BodyState
    """``[T]`` simulated states."""
    target_dir: np.ndarray
    """``[T, 2]`` unit goal direction of the step that led to each frame (frame 0: the first goal)."""
    target_speed: np.ndarray
    """``[T]`` goal speed (m/s), likewise."""
    com_vel: np.ndarray
    """``[T, 2]`` horizontal centre-of-mass velocity over the step that led to each frame (frame 0: zero)."""
    fps: float
    """Frames per second (the control rate)."""

    @property
    def times(self) -> np.ndarray:
        """``[T]`` seconds of each frame."""
        return np.arange(len(self.target_speed)) / self.fps

    def speed_along(self) -> np.ndarray:
        """``[T]`` centre-of-mass speed along the goal direction (m/s): what the heading reward scores."""
        return np.sum(self.com_vel * self.target_dir, axis=1)


@torch.no_grad()
def heading_episode(
    policy: ActorCritic, cfg: TrainConfig, seconds: float, targets: tuple[HeadingTarget, ...], seed: int = 0
) -> HeadingEpisode:
    """One deterministic episode of ``seconds`` from the first clip's start, the goals set as ``targets`` says.

    Each goal is given before the step at its time (the observation the policy acts on carries it);
    early termination is off, so a fall stays in the episode.

    Raises:
        ConfigError: the run's task is not ``heading``, or a goal starts after the episode ends.
    """
    env_cfg = character_config(cfg)
    if env_cfg.task.name != "heading":
        raise ConfigError(f"--targets: run env {cfg.env!r} has task {env_cfg.task.name!r}; heading goals need a "
                          "heading run (humanoid-heading, humanoid-multistyle)")  # fmt: skip
    if targets[-1].at >= seconds:
        raise ConfigError(f"--targets: a goal at {targets[-1].at:g} s lies past the episode's {seconds:g} s")
    env = character_env_for(
        cfg, 1, seed, rsi_prob=0.0, early_termination=(False,) * len(env_cfg.clips), max_episode_seconds=seconds + 1.0,
        threads=env_cfg.threads, task=dataclasses.replace(env_cfg.task, change_seconds=1e12),
    )  # fmt: skip
    steps = max(1, round(seconds / env.dt))
    obs = env.reset_at(torch.zeros(1, dtype=torch.long), torch.zeros(1, dtype=torch.float64))
    states = [env.state.index(slice(0, 1))]
    dirs, speeds, vels = [], [], [np.zeros(2)]
    nxt = 0
    for k in range(steps):
        while nxt < len(targets) and targets[nxt].at <= k * env.dt + 1e-9:
            a = math.radians(targets[nxt].direction)
            direction = torch.tensor([[math.cos(a), math.sin(a)]], dtype=torch.float32)
            obs = env.set_heading_goal(direction, torch.tensor([targets[nxt].speed], dtype=torch.float32))
            nxt += 1
        dirs.append(env.task.target_dir[0].numpy().copy())
        speeds.append(float(env.task.target_speed[0]))
        obs, _, _, extras = env.step(policy.act(obs, deterministic=True)[0])
        states.append(env.state.index(slice(0, 1)))
        vels.append(extras["com_vel"][0, :2].double().numpy())
    stacked = {n: torch.cat([s.as_dict()[n] for s in states]) for n in states[0].as_dict()}
    return HeadingEpisode(
        states=BodyState(**stacked), target_dir=np.array([dirs[0], *dirs]), target_speed=np.array([speeds[0], *speeds]),
        com_vel=np.array(vels), fps=1.0 / env.dt,
    )  # fmt: skip


def segment_summary(
    ep: HeadingEpisode, targets: tuple[HeadingTarget, ...], settle: float = 1.5
) -> list[dict[str, float]]:
    """Per goal: mean speed along it, its ratio to the goal speed and the mean direction error (degrees).

    Over each goal's frames from ``settle`` seconds after it was set (time to turn and speed up; at
    most half the goal's time) to the next goal; frames below the plot's minimum speed leave the direction error out.
    """
    from ampkit.eval.velocity_plot import MIN_SPEED_FOR_DIRECTION

    t = ep.times
    ends = [g.at for g in targets[1:]] + [float(t[-1]) + 1e-9]
    along, speed = ep.speed_along(), np.linalg.norm(ep.com_vel, axis=1)
    out = []
    for g, end in zip(targets, ends, strict=True):
        sel = (t > g.at + min(settle, (end - g.at) / 2)) & (t <= end)  # a short goal: its second half
        moving = sel & (speed >= MIN_SPEED_FOR_DIRECTION)
        cos = np.sum(ep.com_vel[moving] * ep.target_dir[moving], axis=1) / speed[moving]
        mean = float(along[sel].mean()) if sel.any() else float("nan")
        out.append({
            "at": g.at, "direction": g.direction, "speed": g.speed, "speed_along": mean,
            "speed_ratio": mean / g.speed if g.speed > 0 else float("nan"),
            "direction_error": float(np.rad2deg(np.arccos(np.clip(cos, -1, 1))).mean()) if moving.any() else math.nan,
        })  # fmt: skip
    return out


def goal_arrows(ep: HeadingEpisode, length: float = 0.8, height: float = 0.05) -> np.ndarray:
    """``[T, 2, 3]`` floor arrows from each frame's root along the goal, ``length`` m at 1 m/s (0.4 m at least)."""
    root = ep.states.root_pos.double().numpy()
    start = np.concatenate([root[:, :2], np.full((len(root), 1), height)], axis=1)
    scale = np.maximum(0.4, length * ep.target_speed)[:, None]
    end = start + np.concatenate([ep.target_dir * scale, np.zeros((len(root), 1))], axis=1)
    return np.stack([start, end], axis=1)


def write_heading_video(
    ep: HeadingEpisode, character: str, path: str | Path, config: Any = None, progress: bool = True, title: str = ""
) -> tuple[int, Path]:
    """The episode as a video, the goal drawn as an arrow, the velocity plot beside it with a cursor.

    ``config`` is a :class:`ampkit.eval.render.RenderConfig` (overlay layout). The plot also goes
    to ``path`` with the suffix ``.png``. Returns ``(frames written, plot path)``.
    """
    from ampkit.characters import get_character
    from ampkit.eval.render import MotionRenderer, states_to_qpos
    from ampkit.eval.velocity_plot import beside, figure_panel, save_velocity_plot, velocity_figure
    from ampkit.eval.video import write_video

    path = Path(path)
    t = ep.times

    def figure() -> Any:
        return velocity_figure(t, ep.target_dir, ep.target_speed, ep.com_vel, title)

    plot = save_velocity_plot(figure(), path.with_suffix(".png"))
    spec = get_character(character)
    with MotionRenderer(spec, config) as r:
        panel, column, rows = figure_panel(figure(), r.cfg.height)
        q = states_to_qpos(spec, r.model, ep.states)
        frames = r.frames(q, fps=ep.fps, arrows=goal_arrows(ep))
        framed = (beside(f, panel, column(float(t[i])), rows) for i, f in enumerate(frames))
        count = write_video(framed, path, ep.fps, len(q), progress=progress)
    return count, plot
