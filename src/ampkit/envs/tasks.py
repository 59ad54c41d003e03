"""Task rewards as pure kernels, and the goal bookkeeping of each task (AMP paper, Peng et al. 2021).

A task owns its goals (``[N, ...]`` tensors), resamples them, turns them into policy
observation features in the character's heading frame, and scores a step with one of the
pure reward functions below. The character environment knows nothing else about tasks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ampkit.errors import ConfigError

TASKS = ("imitate", "heading", "location")
PI = math.pi + 1e-9
"""The bound of ``TaskConfig.goal_angle``: pi, with room for a curriculum's interpolated end point."""


def check_goal_angle(angle: tuple[float, float] | None, field: str) -> None:
    """ConfigError naming ``field`` unless ``angle`` is None or a range ``(low, high)`` within ``[-pi, pi]``."""
    if angle is not None and not -PI <= angle[0] <= angle[1] <= PI:
        raise ConfigError(f"{field}={angle}: need -pi <= low <= high <= pi (radians), or None")


SPEED_ERRORS = ("absolute", "relative")
RELATIVE_FLOOR = 0.1
"""m/s: a relative speed error divides by ``max(v*, this)``, so a target of 0 stays finite."""


def heading_reward(
    target_dir: torch.Tensor,
    target_speed: torch.Tensor,
    com_vel: torch.Tensor,
    kernel: float | torch.Tensor = 0.25,
    relative: bool = False,
) -> torch.Tensor:
    """Target heading: ``r = exp(-k (v* - d* . v_com)^2)``, ``k = 0.25`` in the AMP paper.

    With ``relative`` the error is a fraction of the target, ``r = exp(-k ((v* - d* . v_com) / max(v*, 0.1))^2)``:
    standing still then earns ``exp(-k)`` at every target speed of at least 0.1 m/s (below, the 0.1 m/s
    floor pays it more: ``exp(-k / 4)`` at 0.05, 1 at 0), where the absolute error pays it ``exp(-k v*^2)``,
    most at the slowest targets.

    Args:
        target_dir: ``[N, 2]`` unit target direction ``d*`` on the ground plane.
        target_speed: ``[N]`` target speed ``v*`` in m/s.
        com_vel: ``[N, 2]`` horizontal centre-of-mass velocity in m/s.
        kernel: ``k`` in 1/(m/s)^2 (dimensionless when ``relative``), one for all or ``[N]`` per environment.
        relative: divide the error by the target speed.

    Returns:
        ``[N]`` rewards in ``(0, 1]``.
    """
    along = (target_dir * com_vel).sum(-1)
    err = target_speed - along
    if relative:
        err = err / target_speed.clamp(min=RELATIVE_FLOOR)
    return torch.exp(-kernel * err.square())


def location_reward(
    target_pos: torch.Tensor, root_pos: torch.Tensor, target_speed: torch.Tensor, com_vel: torch.Tensor
) -> torch.Tensor:
    """Target location: ``r = 0.7 exp(-0.5 |x* - x_root|^2) + 0.3 exp(-max(0, v* - d* . v_com)^2)``.

    ``d*`` is the unit direction from the root to the target (zero at the target itself, where
    the velocity term is then ``exp(-v*^2)``).

    Args:
        target_pos: ``[N, 2]`` target ``x*`` on the ground plane.
        root_pos: ``[N, 2]`` root position on the ground plane.
        target_speed: ``[N]`` speed ``v*`` to approach with, m/s.
        com_vel: ``[N, 2]`` horizontal centre-of-mass velocity.

    Returns:
        ``[N]`` rewards in ``(0, 1]``.
    """
    delta = target_pos - root_pos
    dist2 = delta.square().sum(-1)
    d = delta / dist2.sqrt().clamp(min=1e-6)[:, None]
    shortfall = (target_speed - (d * com_vel).sum(-1)).clamp(min=0.0)
    return 0.7 * torch.exp(-0.5 * dist2) + 0.3 * torch.exp(-shortfall.square())


def to_heading_frame(vec: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
    """Rotate world-plane vectors ``[N, 2]`` by ``-heading [N]`` (radians) into the heading frame."""
    c, s = torch.cos(heading), torch.sin(heading)
    return torch.stack((c * vec[:, 0] + s * vec[:, 1], -s * vec[:, 0] + c * vec[:, 1]), dim=-1)


@dataclass(frozen=True)
class TaskConfig:
    """The task and the ranges of its goals."""

    name: str = "imitate"
    """``imitate`` (no goal, reward 0), ``heading`` or ``location``."""
    speed_range: tuple[float, float] = (0.5, 1.5)
    """Target speeds ``v*`` are drawn uniformly from this range (m/s)."""
    change_seconds: float = 5.0
    """Heading: mean time between resamplings of direction and speed (exponential)."""
    location_radius: tuple[float, float] = (1.0, 5.0)
    """Location: new targets appear this far (m) from the root, in a uniformly random direction."""
    reach_radius: float = 0.5
    """Location: a target closer than this is replaced by a new one."""
    start_goal_spread: float | None = None
    """The first goal of each episode continues the start state's own motion: it points along the start
    facing (plus the ``goal_angle`` draw where that is set) and asks for the start state's horizontal root
    speed plus uniform noise of +- this (m/s), clipped to the target speed range. A character started
    mid-clip is thus first asked for what it is already doing (with walk + run: a run start gets a run
    goal ahead); every later goal is drawn as usual. None: the first goal is drawn like the later ones."""
    goal_angle: tuple[float, float] | None = None
    """The direction of each new goal (heading, or the way to a new location) relative to the character's
    facing at that moment, uniform in this range (radians, within ``[-pi, pi]``), e.g. ``(-0.5, 0.5)`` for
    goals roughly ahead; a curriculum can widen it (``task.goal_angle``). None: uniform over the circle in
    the world frame, as the paper draws them."""
    speed_kernel: float = 0.25
    """Heading: ``k`` of the reward ``exp(-k (v* - d* . v)^2)`` (1/(m/s)^2). The paper's 0.25 suits a humanoid
    at 1-5 m/s; at a robot's 0.1-0.8 m/s it pays a robot that stands still 0.85 or more of the full reward.
    Legged-robot velocity trackers use ``exp(-e^2 / 0.25)``, i.e. 4: standing then earns exp(-4 v*^2)."""
    speed_error: str = "absolute"
    """Heading: ``absolute`` scores the error ``e = v* - d* . v`` in m/s; ``relative`` scores ``e / v*`` (a
    fraction of the target, ``speed_kernel`` then dimensionless; ``e / max(v*, 0.1)``), so that standing still
    earns ``exp(-k)`` at every target of 0.1 m/s or more instead of most at the slowest ones."""

    def __post_init__(self) -> None:
        if self.name not in TASKS:
            raise ConfigError(f"task.name={self.name!r}: use one of {TASKS}")
        lo, hi = self.speed_range
        if not 0 <= lo <= hi:
            raise ConfigError(f"task.speed_range={self.speed_range}: need 0 <= low <= high")
        if self.change_seconds <= 0:
            raise ConfigError(f"task.change_seconds={self.change_seconds}: must be positive")
        if not 0 < self.location_radius[0] <= self.location_radius[1]:
            raise ConfigError(f"task.location_radius={self.location_radius}: need 0 < low <= high")
        if self.start_goal_spread is not None and not self.start_goal_spread >= 0:
            raise ConfigError(f"task.start_goal_spread={self.start_goal_spread}: must be >= 0 (m/s), or None")
        if not self.speed_kernel > 0:
            raise ConfigError(f"task.speed_kernel={self.speed_kernel}: must be positive (1/(m/s)^2; the paper's 0.25)")
        if self.speed_error not in SPEED_ERRORS:
            raise ConfigError(f"task.speed_error={self.speed_error!r}: use one of {SPEED_ERRORS}")
        if self.reach_radius <= 0:
            raise ConfigError(f"task.reach_radius={self.reach_radius}: must be positive")
        check_goal_angle(self.goal_angle, "task.goal_angle")

    @property
    def obs_dim(self) -> int:
        """Goal features in the policy observation: 0, 3 (direction, speed) or 2 (target offset)."""
        return {"imitate": 0, "heading": 3, "location": 2}[self.name]


class Task:
    """Goals of ``N`` environments for one :class:`TaskConfig`."""

    def __init__(self, cfg: TaskConfig, num_envs: int, dt: float, generator: torch.Generator) -> None:
        """Allocate goals; ``generator`` draws every goal."""
        self.cfg = cfg
        self.dt = dt
        self.gen = generator
        self.target_dir = torch.zeros(num_envs, 2)
        self.target_dir[:, 0] = 1.0
        self.target_speed = torch.zeros(num_envs)
        self.target_pos = torch.zeros(num_envs, 2)
        self.speed_bounds: torch.Tensor | None = None
        """``[N, 2]`` per-environment ``(low, high)`` of target speeds (a multi-style env's per-style
        ranges), or None: ``cfg.speed_range`` for all."""
        self.kernels: torch.Tensor | None = None
        """``[N]`` per-environment heading kernels (a multi-style env's per-style ones), or None:
        ``cfg.speed_kernel`` for all."""
        self.angle_bounds: torch.Tensor | None = None
        """``[N, 2]`` per-environment ``(low, high)`` of new goals' angles to the facing (a multi-style env's
        per-style ones; 0 where ``angle_ranged`` is off), or None: ``cfg.goal_angle`` for all."""
        self.angle_ranged: torch.Tensor | None = None
        """``[N]`` bool beside ``angle_bounds``: the environment draws within its bounds (else over the circle)."""

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The goals (for exact resume)."""
        out = {"target_dir": self.target_dir, "target_speed": self.target_speed, "target_pos": self.target_pos}
        if self.speed_bounds is not None:
            out["speed_bounds"] = self.speed_bounds
        if self.kernels is not None:
            out["kernels"] = self.kernels
        if self.angle_bounds is not None and self.angle_ranged is not None:  # finite: checkpoints refuse nan
            out["angle_bounds"], out["angle_ranged"] = self.angle_bounds, self.angle_ranged
        return out

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore goals written by :meth:`state_dict`."""
        for k in ("target_dir", "target_speed", "target_pos"):
            getattr(self, k).copy_(state[k])
        if "speed_bounds" in state:
            self.speed_bounds = state["speed_bounds"].clone()
        if "kernels" in state:
            self.kernels = state["kernels"].clone()
        if "angle_bounds" in state:
            self.angle_bounds, self.angle_ranged = state["angle_bounds"].clone(), state["angle_ranged"].clone()

    def set_speed_bounds(self, ids: torch.Tensor, bounds: torch.Tensor, redraw: bool = False) -> None:
        """Draw the target speeds of environments ``ids [n]`` from ``bounds [n, 2]`` from now on.

        With ``redraw`` their current target speeds are drawn anew at once (a style switch).
        """
        if self.speed_bounds is None:
            self.speed_bounds = torch.tensor(self.cfg.speed_range, dtype=torch.float32).repeat(
                self.target_speed.shape[0], 1
            )
        self.speed_bounds[ids] = bounds.to(self.speed_bounds.dtype)
        if redraw and ids.numel() and self.cfg.name != "imitate":
            self.target_speed[ids] = self._speeds(ids)

    def set_kernels(self, ids: torch.Tensor, kernels: torch.Tensor) -> None:
        """Reward the heading of environments ``ids [n]`` with ``kernels [n]`` (``k`` of ``exp(-k e^2)``) from now."""
        if self.kernels is None:
            self.kernels = torch.full(self.target_speed.shape, self.cfg.speed_kernel)
        self.kernels[ids] = kernels.to(self.kernels.dtype)

    def set_angle_bounds(self, ids: torch.Tensor, bounds: torch.Tensor) -> None:
        """Draw new goals of environments ``ids [n]`` within ``bounds [n, 2]`` radians of the facing from now on.

        A row of nan draws them uniformly over the circle, as ``cfg.goal_angle = None`` does.
        """
        if self.angle_bounds is None or self.angle_ranged is None:
            n, ranged = self.target_speed.shape[0], self.cfg.goal_angle is not None
            self.angle_bounds = torch.tensor(self.cfg.goal_angle or (0.0, 0.0), dtype=torch.float32).repeat(n, 1)
            self.angle_ranged = torch.full((n,), ranged)
        b = bounds.to(torch.float32)
        self.angle_ranged[ids] = torch.isfinite(b[:, 0])
        self.angle_bounds[ids] = b.nan_to_num(0.0)

    def redraw_headings(self, ids: torch.Tensor, facing: torch.Tensor) -> None:
        """New heading directions (not speeds) for environments ``ids [n]`` facing ``facing [n]`` radians.

        Drawn as a mid-episode change draws them (within the angle range where one applies); a multi-style
        env's switch into a style with its own ``goal_angle``.
        """
        if ids.numel() == 0 or self.cfg.name != "heading":
            return
        a = self._angles(ids, facing, torch.rand(ids.shape[0], generator=self.gen), first=False)
        self.target_dir[ids] = torch.stack((torch.cos(a), torch.sin(a)), dim=-1)

    def _angles(self, ids: torch.Tensor, facing: torch.Tensor, u: torch.Tensor, first: bool) -> torch.Tensor:
        """``[n]`` world directions (radians) of new goals of environments ``ids [n]`` facing ``facing [n]``.

        ``u [n]`` uniform in [0, 1). Where an angle range applies (``angle_bounds``, else ``cfg.goal_angle``):
        the facing plus ``low + (high - low) u``; elsewhere ``2 pi u``, or the facing itself for an episode's
        ``first`` goal under ``cfg.start_goal_spread``.
        """
        if self.angle_bounds is None and self.cfg.goal_angle is None:
            return facing.to(u.dtype) if first else 2 * math.pi * u
        if self.angle_bounds is None or self.angle_ranged is None:
            lo, hi = (torch.full(u.shape, float(v)) for v in self.cfg.goal_angle)  # type: ignore[union-attr]
            ranged = torch.ones(u.shape, dtype=torch.bool)
        else:
            lo, hi = self.angle_bounds[ids, 0].to(u.dtype), self.angle_bounds[ids, 1].to(u.dtype)
            ranged = self.angle_ranged[ids]
        free = facing.to(u.dtype) if first else 2 * math.pi * u
        return torch.where(ranged, facing.to(u.dtype) + lo + (hi - lo) * u, free)

    def _speeds(self, ids: torch.Tensor, start_speed: torch.Tensor | None = None) -> torch.Tensor:
        """``[n]`` target speeds for environments ``ids [n]``, uniform in their ranges.

        Given ``start_speed [n]`` and ``cfg.start_goal_spread``: uniform within the spread of the start
        speed, clipped to the ranges.
        """
        u = torch.rand(ids.shape[0], generator=self.gen)
        if self.speed_bounds is None:
            lo, hi = (torch.full(u.shape, float(v)) for v in self.cfg.speed_range)
        else:
            lo, hi = self.speed_bounds[ids, 0], self.speed_bounds[ids, 1]
        w = self.cfg.start_goal_spread
        if start_speed is None or w is None:
            return lo + (hi - lo) * u
        return torch.minimum(torch.maximum(start_speed.to(u.dtype) + w * (2 * u - 1), lo), hi)

    def reset(
        self, ids: torch.Tensor, root_xy: torch.Tensor, facing: torch.Tensor, start_speed: torch.Tensor | None = None
    ) -> None:
        """New goals for environments ``ids [n]`` at ``root_xy [n, 2]``, facing ``facing [n]`` radians about z.

        The facing is used where an angle range applies (``cfg.goal_angle``, or ``angle_bounds``);
        ``start_speed [n]`` (m/s, an episode's start state) marks the first goal of an episode, which follows
        the start where ``cfg.start_goal_spread`` is set.
        """
        n = ids.shape[0]
        if n == 0 or self.cfg.name == "imitate":
            return
        u = torch.rand(n, generator=self.gen)
        a = self._angles(ids, facing, u, first=start_speed is not None and self.cfg.start_goal_spread is not None)
        unit = torch.stack((torch.cos(a), torch.sin(a)), dim=-1)
        self.target_speed[ids] = self._speeds(ids, start_speed)
        if self.cfg.name == "heading":
            self.target_dir[ids] = unit
        else:
            lo, hi = self.cfg.location_radius
            r = lo + (hi - lo) * torch.rand(n, generator=self.gen)
            self.target_pos[ids] = root_xy + r[:, None] * unit

    def update(self, root_xy: torch.Tensor, facing: torch.Tensor) -> None:
        """Resample during the episode: headings at random times, locations once reached.

        ``root_xy [N, 2]`` and ``facing [N]`` (radians) are every environment's root position and facing.
        """
        if self.cfg.name == "heading":
            change = torch.rand(root_xy.shape[0], generator=self.gen) < self.dt / self.cfg.change_seconds
        elif self.cfg.name == "location":
            change = (self.target_pos - root_xy).norm(dim=-1) < self.cfg.reach_radius
        else:
            return
        ids = torch.nonzero(change).squeeze(-1)
        self.reset(ids, root_xy[ids], facing[ids])

    def reward(self, root_xy: torch.Tensor, com_vel: torch.Tensor) -> torch.Tensor:
        """``[N]`` task rewards (zeros for ``imitate``)."""
        if self.cfg.name == "heading":
            k = self.cfg.speed_kernel if self.kernels is None else self.kernels
            relative = self.cfg.speed_error == "relative"
            return heading_reward(self.target_dir, self.target_speed, com_vel, k, relative)
        if self.cfg.name == "location":
            return location_reward(self.target_pos, root_xy, self.target_speed, com_vel)
        return torch.zeros(root_xy.shape[0])

    def speed_along(self, root_xy: torch.Tensor, com_vel: torch.Tensor) -> torch.Tensor:
        """``[N]`` centre-of-mass speed towards the goal, m/s: ``d* . v_com``.

        ``d*`` is the target heading, or the unit direction from the root to the target location (zeros
        for ``imitate``).

        Args:
            root_xy: ``[N, 2]`` root positions on the ground plane.
            com_vel: ``[N, 2]`` horizontal centre-of-mass velocities.
        """
        if self.cfg.name == "heading":
            return (self.target_dir * com_vel).sum(-1)
        if self.cfg.name == "location":
            delta = self.target_pos - root_xy
            return (delta * com_vel).sum(-1) / delta.norm(dim=-1).clamp(min=1e-6)
        return torch.zeros(root_xy.shape[0])

    def observation(self, root_xy: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        """``[N, obs_dim]`` goal features in the heading frame (``heading [N]`` radians)."""
        if self.cfg.name == "heading":
            local = to_heading_frame(self.target_dir, heading)
            return torch.cat((local, self.target_speed[:, None]), dim=-1)
        if self.cfg.name == "location":
            return to_heading_frame(self.target_pos - root_xy, heading)
        return torch.zeros(root_xy.shape[0], 0)
