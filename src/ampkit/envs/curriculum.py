"""Curricula that widen a range as a tracked metric passes a threshold.

A :class:`ThresholdCurriculum` holds a level in ``[0, 1]`` and interpolates a range between an
easy start and a hard end (e.g. target speed ``[0.5, 1.0]`` -> ``[0.0, 4.0]`` m/s, or a
randomisation strength). Each :meth:`update` takes the metric's latest value, keeps an
exponential moving average, and raises the level by ``step`` whenever the average passes the
threshold (then waits ``patience`` updates before it may rise again). The average starts afresh at
each new level, so that the next rise is judged on values measured there alone. Its state round-trips
through ``state_dict`` so that a resumed run continues where it stopped.

The trainer runs it (``TrainConfig.curriculum``): after every iteration it feeds the logged
statistic named by ``metric`` and sets the environment's ``target`` range to :attr:`range`
(``CharacterEnv.set_curriculum_range``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ampkit.envs.randomization import DomainRandomizationConfig, Range
from ampkit.errors import ConfigError

#: Statistics the trainer logs only in some iterations (no episode ended, nothing to repair, every
#: ``style_distance_every``): an iteration without them leaves the curriculum as it is.
SOMETIMES_LOGGED = ("episode/", "health/", "train/style_distance")

CURRICULUM_TARGETS = (
    "task.speed_range",
    "task.location_radius",
    "task.goal_angle",
    "randomization.friction",
    "randomization.mass_scale",
    "randomization.pd_gain_scale",
    "randomization.push_velocity",
)
"""The ranges a curriculum can widen: a character environment's task goals or randomisation ranges."""

EPISODE_METRICS = ("episode/length", "episode/task_return")
"""The per-episode statistics the trainer logs (absent in an iteration where no episode ended)."""


def check_target(target: str, task: str, randomization: DomainRandomizationConfig | None) -> None:
    """ConfigError unless a curriculum on ``target`` would change what an environment draws.

    Args:
        target: one of :data:`CURRICULUM_TARGETS`.
        task: the environment's task name (``imitate``, ``heading``, ``location``).
        randomization: its randomisation config, or None.
    """
    head, _, name = target.partition(".")
    if target not in CURRICULUM_TARGETS:
        raise ConfigError(f"curriculum target {target!r}: choose one of {CURRICULUM_TARGETS}")
    if head == "task" and (task == "imitate" or (name == "location_radius" and task != "location")):
        need = "a location task" if name == "location_radius" else "a heading or location task"
        raise ConfigError(f"curriculum target {target!r}: the {task} task draws no such goal; it needs {need} "
                          "(env_config.task.name)")  # fmt: skip
    if head == "randomization" and (randomization is None or getattr(randomization, name) is None):
        raise ConfigError(f"curriculum target {target!r}: this environment does not randomise {name}; "
                          f"set CharacterEnvConfig.randomization.{name} to a Range first")  # fmt: skip
    if name == "push_velocity" and randomization is not None and randomization.push_interval_s is None:
        raise ConfigError(f"curriculum target {target!r}: this environment does not push (randomization."
                          "push_interval_s is None); set it to the seconds between pushes first")  # fmt: skip


@dataclass(frozen=True)
class CurriculumConfig:
    """When and how far a curriculum advances."""

    start: Range
    """The range at level 0 (easy)."""
    end: Range
    """The range at level 1 (hard)."""
    threshold: float
    """The metric's moving average that must be reached to advance."""
    step: float = 0.1
    """Level increase per advance (``0 < step <= 1``)."""
    ema: float = 0.9
    """Smoothing of the metric's moving average (``0 <= ema < 1``; 0: no smoothing)."""
    patience: int = 5
    """Updates to wait after an advance before the next one."""
    higher_is_better: bool = True
    """Advance when the average is >= threshold (True) or <= threshold (False)."""
    metric: str = "episode/length"
    """The training statistic that is tracked (a key of the trainer's log, e.g. ``episode/length``,
    ``reward/task``, ``train/style_distance``); iterations in which it is absent (:data:`SOMETIMES_LOGGED`: no
    episode ended, not a ``style_distance_every`` iteration) leave the curriculum as it is. Not an ``eval/`` key:
    the periodic evaluation runs after the curriculum's update."""
    target: str = "task.speed_range"
    """The environment range it widens: one of :data:`CURRICULUM_TARGETS`."""

    def __post_init__(self) -> None:
        if not 0 < self.step <= 1:
            raise ConfigError(f"CurriculumConfig.step = {self.step}: must be in (0, 1]")
        if not 0 <= self.ema < 1:
            raise ConfigError(f"CurriculumConfig.ema = {self.ema}: must be in [0, 1)")
        if self.patience < 0:
            raise ConfigError(f"CurriculumConfig.patience = {self.patience}: must be >= 0")
        if self.metric.startswith("eval/"):
            raise ConfigError(
                f"CurriculumConfig.metric = {self.metric!r}: the periodic evaluation runs after the curriculum's "
                "update, so it never sees eval/ keys; track a training statistic (episode/length, reward/task, "
                "train/style_distance)"
            )
        if self.target not in CURRICULUM_TARGETS:
            raise ConfigError(f"CurriculumConfig.target = {self.target!r}: choose one of {CURRICULUM_TARGETS}")
        if not self.metric:
            raise ConfigError("CurriculumConfig.metric is empty: name a logged statistic, e.g. episode/length")
        if self.metric.startswith("episode/") and self.metric not in EPISODE_METRICS:
            raise ConfigError(f"CurriculumConfig.metric = {self.metric!r}: the episode statistics are "
                              f"{EPISODE_METRICS}")  # fmt: skip


class ThresholdCurriculum:
    """A level in ``[0, 1]`` that rises with a tracked metric."""

    def __init__(self, cfg: CurriculumConfig) -> None:
        """Start at level 0 with no history."""
        self.cfg = cfg
        self.level = 0.0
        self.average: float | None = None
        self.wait = 0

    def update(self, metric: float) -> bool:
        """Feed the latest metric value; returns True if the level rose."""
        c = self.cfg
        self.average = metric if self.average is None else c.ema * self.average + (1 - c.ema) * metric
        if self.wait > 0:
            self.wait -= 1
            return False
        passed = self.average >= c.threshold if c.higher_is_better else self.average <= c.threshold
        if passed and self.level < 1.0:
            self.level = min(1.0, round(self.level + c.step, 12))  # ten steps of 0.1 reach 1.0, not 1 - 1e-16
            self.wait = c.patience
            self.average = None  # what the easier level scored must not carry the next rise
            return True
        return False

    @property
    def range(self) -> Range:
        """The current range: ``start + level * (end - start)`` for both bounds."""
        s, e, a = self.cfg.start, self.cfg.end, self.level
        return Range(s.low + a * (e.low - s.low), s.high + a * (e.high - s.high))

    def state_dict(self) -> dict[str, float | int | None]:
        """The mutable state, for checkpoints."""
        return {"level": self.level, "average": self.average, "wait": self.wait}

    def load_state_dict(self, state: dict[str, float | int | None]) -> None:
        """Restore :meth:`state_dict`'s output."""
        self.level = float(state["level"] or 0.0)
        self.average = None if state["average"] is None else float(state["average"])
        self.wait = int(state["wait"] or 0)
