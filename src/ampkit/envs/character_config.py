"""The configuration of a character environment (:class:`~ampkit.envs.character_env.CharacterEnv`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ampkit.envs.adaptive_starts import AdaptiveStartConfig
from ampkit.envs.randomization import DomainRandomizationConfig
from ampkit.envs.safety import SafetyRewardConfig
from ampkit.envs.tasks import TaskConfig
from ampkit.errors import ConfigError

_NO_TERMINATION_WORDS = ("roll", "getup", "get_up", "crawl")


def falls_end_episodes(clip: str) -> bool:
    """The default early-termination switch of a clip: off where its name says it lies on the floor by design.

    The words are roll, getup, get_up and crawl, in the file's stem only: a folder named ``controller`` is no roll.
    """
    name = Path(str(clip)).stem.lower()
    return not any(w in name for w in _NO_TERMINATION_WORDS)


@dataclass(frozen=True)
class CharacterEnvConfig:
    """A character imitating clips, optionally while solving a task."""

    character: str = "humanoid"
    """Character name (``humanoid``, ``a1`` ...), or a robot's TOML file (:mod:`ampkit.characters.spec_file`)."""
    clips: tuple[str, ...] = ("humanoid3d_walk",)
    """Reference clips: shipped names or paths (.txt, .npz)."""
    clip_weights: tuple[float, ...] | None = None
    """Sampling weight per clip; None: proportional to duration."""
    reference_velocity: str = "forward"
    """How the clips' frame velocities (reference windows, RSI starts) are taken: forward differences (half a
    frame ahead of their frame) or central ones (:class:`ampkit.motion.library.MotionLibrary`)."""
    control_hz: float = 30.0
    """Policy rate."""
    sim_hz: float = 600.0
    """Physics rate (a whole multiple of ``control_hz``)."""
    threads: int = 0
    """Physics threads; 0: all CPU cores."""
    physics: str = "cpu"
    """Physics backend: ``cpu`` (MuJoCo on ``threads`` CPU threads, :class:`~ampkit.sim.BatchSim`), or ``warp``
    / ``warp:DEVICE`` (MuJoCo Warp, :class:`~ampkit.sim.warp_sim.WarpSim`, on ``cuda`` or the Warp device
    named: ``warp:cuda:1``, ``warp:cpu``). MuJoCo Warp drives ball joints with ``position3`` servos, and
    has no randomisation or safety read-outs here."""
    rsi_prob: float = 0.85
    """Probability that a reset starts at a random clip time (else at the clip's start)."""
    adaptive_starts: AdaptiveStartConfig | None = None
    """Draw those random times more often where episodes started recently fell (per clip phase bin,
    :mod:`ampkit.envs.adaptive_starts`); None: uniform over the clip."""
    early_termination: tuple[bool, ...] | None = None
    """Per clip: end the episode at a fall (see ``ground_margin``). None: on, except for clips whose
    names contain roll, getup or crawl."""
    ground_margin: float = 0.03
    """A body that the reference clip brings within this distance (m) of the floor in some frame may touch
    the ground in that clip (a cartwheel's wrists, a roll's back); the feet always may. A fall is a contact
    of any other body: it ends the episode where ``early_termination`` holds and counts in the evaluation."""
    max_episode_seconds: float = 10.0
    """Time limit of an episode."""
    history: int = 2
    """AMP window length ``K`` in frames (1 to 32; 2 by default)."""
    global_obs: bool = False
    """Features in world coordinates (root rotation, velocities and key-body offsets not turned into the
    heading frame, :func:`ampkit.features.amp_features`), for the discriminator's windows and the policy's
    observation alike; False: in the heading frame (the default of AMP)."""
    action_scale: float = 1.0
    """PD target = offset + action_scale * action (radians per unit action)."""
    action_offset: str = "reference_mean"
    """``reference_mean`` (mean pose of the clips) or ``zero``."""
    action_clip: float = 3.0
    """Actions are clamped to ``[-action_clip, action_clip]`` before scaling."""
    task: TaskConfig = field(default_factory=TaskConfig)
    """The task and its goal ranges."""
    randomization: DomainRandomizationConfig | None = None
    """Domain randomisation (friction, masses, PD gains, action delay, pushes, observation noise),
    redrawn for each environment at its reset; None: the nominal model."""
    safety: SafetyRewardConfig | None = None
    """Safety penalties (joint torque, action rate, foot impact, stumble, foot clearance) added to the
    task reward with their weights, each logged as ``extras["safety/<term>"]``; None: no read-outs, no terms."""

    def __post_init__(self) -> None:
        if not self.clips:
            raise ConfigError("CharacterEnvConfig.clips: give at least one clip name or path")
        if self.clip_weights is not None and len(self.clip_weights) != len(self.clips):
            raise ConfigError(f"clip_weights: need {len(self.clips)} weights (one per clip), got {self.clip_weights}")
        if self.early_termination is not None and len(self.early_termination) != len(self.clips):
            raise ConfigError(f"early_termination: need {len(self.clips)} flags (one per clip)")
        if not 0.0 <= self.rsi_prob <= 1.0:
            raise ConfigError(f"rsi_prob={self.rsi_prob}: must lie in [0, 1]")
        if self.max_episode_seconds * self.control_hz < 1:
            raise ConfigError(f"max_episode_seconds={self.max_episode_seconds}: must be at least one control step")
        if not 1 <= self.history <= 32:
            raise ConfigError(f"history={self.history}: use 1 to 32 frames (2 by default)")
        if self.action_scale <= 0 or self.action_clip <= 0:
            raise ConfigError("action_scale and action_clip must be positive")
        if not 0.0 <= self.ground_margin <= 1.0:
            raise ConfigError(f"ground_margin={self.ground_margin}: use 0 to 1 m (0.03 by default)")
        if self.reference_velocity not in ("forward", "central"):
            raise ConfigError(f"reference_velocity={self.reference_velocity!r}: use forward or central")
        if self.action_offset not in ("reference_mean", "zero"):
            raise ConfigError(f"action_offset={self.action_offset!r}: use reference_mean or zero")
        if self.physics != "cpu" and self.physics.partition(":")[0] != "warp":
            raise ConfigError(f"physics={self.physics!r}: use cpu, warp or warp:DEVICE (e.g. warp:cuda:0)")
        if self.physics != "cpu" and (self.randomization is not None or self.safety is not None):
            raise ConfigError(
                f"physics={self.physics!r} has no per-environment models or safety read-outs: set randomization "
                "and safety to None, or use physics='cpu'"
            )

    def termination_flags(self) -> tuple[bool, ...]:
        """The per-clip early-termination switches, defaults resolved."""
        if self.early_termination is not None:
            return self.early_termination
        return tuple(falls_end_episodes(c) for c in self.clips)
