"""The environment registry: names to typed environment configs, and the environments built from them.

To add an environment, call :func:`register` with an :class:`EnvEntry` (usually at the bottom of
this file). Nothing here is about training: the training defaults that suit each environment live
in :mod:`ampkit.train.recipes`. A run saves its environment's resolved config (:data:`EnvConfig`)
with every checkpoint and rebuilds the environment from it with :func:`build_env`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
from ampkit.envs.character_multistyle import CharacterMultiStyleConfig, CharacterMultiStyleEnv
from ampkit.envs.toy_multistyle import ToyMultiStyleConfig, ToyMultiStyleEnv
from ampkit.envs.toy_style import ToyStyleConfig, ToyStyleEnv
from ampkit.envs.vec_env import VecEnv
from ampkit.errors import ConfigError

EnvConfig = CharacterEnvConfig | CharacterMultiStyleConfig | ToyStyleConfig | ToyMultiStyleConfig
"""The config types an environment is built from."""

ENV_CONFIG_TYPES: dict[str, type[Any]] = {
    c.__name__: c for c in (CharacterEnvConfig, CharacterMultiStyleConfig, ToyStyleConfig, ToyMultiStyleConfig)
}
"""Config class names (as saved in a run's ``config.json``) to classes."""


@dataclass(frozen=True)
class EnvEntry:
    """A registered environment: a name, a few words for ``ampkit envs``, and its typed config."""

    name: str
    """Registry name, used as ``ampkit train --env NAME``."""
    character: str
    """The character it simulates (``point`` for toy environments)."""
    task: str
    """Short task name."""
    description: str
    """One line for ``ampkit envs``."""
    env_config: EnvConfig
    """The environment's own config; :func:`build_env` picks the environment class from its type and
    :func:`make_env` overrides it field by field."""

    @property
    def is_character(self) -> bool:
        """A physics character (MuJoCo) rather than a toy: it has clips to compare a policy against."""
        return isinstance(self.env_config, CharacterEnvConfig)

    def make(self, num_envs: int, seed: int) -> VecEnv:
        """Build the environment with its registered config."""
        return build_env(self.env_config, num_envs, seed)


_REGISTRY: dict[str, EnvEntry] = {}


def register(entry: EnvEntry) -> None:
    """Add an environment to the registry (a name may be registered once)."""
    if entry.name in _REGISTRY:
        raise ValueError(f"environment {entry.name!r} is already registered")
    _REGISTRY[entry.name] = entry


def get_env(name: str) -> EnvEntry:
    """The registry entry called ``name``."""
    if name not in _REGISTRY:
        raise ConfigError(f"--env {name!r} is not registered; choose one of {sorted(_REGISTRY)} (see `ampkit envs`)")
    return _REGISTRY[name]


def list_envs() -> list[EnvEntry]:
    """All registered environments, in registration order."""
    return list(_REGISTRY.values())


def env_config_with(name: str, **overrides: Any) -> EnvConfig:
    """Registered environment ``name``'s config with fields replaced (e.g. ``clips``); ConfigError naming bad ones."""
    cfg = get_env(name).env_config
    if not overrides:
        return cfg
    names = {f.name for f in dataclasses.fields(cfg)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise ConfigError(f"--env {name!r} has no option(s) {bad}; choose from {sorted(names)}")
    return dataclasses.replace(cfg, **overrides)


def build_env(cfg: EnvConfig, num_envs: int, seed: int) -> VecEnv:
    """The environment that config ``cfg`` describes (its class follows from the config's type)."""
    if isinstance(cfg, CharacterMultiStyleConfig):  # before its base class
        return CharacterMultiStyleEnv(num_envs, seed, cfg)
    if isinstance(cfg, CharacterEnvConfig):
        return CharacterEnv(num_envs, seed, cfg)
    if isinstance(cfg, ToyMultiStyleConfig):
        return ToyMultiStyleEnv(num_envs, seed, cfg)
    if isinstance(cfg, ToyStyleConfig):
        return ToyStyleEnv(num_envs, seed, cfg)
    raise ConfigError(f"no environment is built from a {type(cfg).__name__}; use one of {sorted(ENV_CONFIG_TYPES)}")


def make_env(name: str, num_envs: int, seed: int, **overrides: Any) -> VecEnv:
    """Build registered environment ``name``; ``overrides`` replace fields of its ``env_config`` (e.g. ``clips``)."""
    return build_env(env_config_with(name, **overrides), num_envs, seed)


register(
    EnvEntry(
        name="toy-style",
        character="point",
        task="reach goals",
        description="2D point reaching goals; its reference motion zig-zags at a steady speed (learns in ~1 min)",
        env_config=ToyStyleConfig(),
    )
)


register(
    EnvEntry(
        name="toy-multistyle",
        character="point",
        task="reach goals",
        description="toy-style with two commanded styles (zig-zag, straight glide): Multi-AMP, one prior per style",
        env_config=ToyMultiStyleConfig(switch_prob=0.01),
    )
)


def _character_entry(name: str, task: str, description: str, cfg: CharacterEnvConfig) -> EnvEntry:
    return EnvEntry(name, cfg.character, task, description, cfg)


def _register_characters() -> None:
    from ampkit.envs.tasks import TaskConfig

    walk = CharacterEnvConfig()
    register(_character_entry("humanoid-imitate", "imitate", "DeepMimic humanoid imitating humanoid3d_walk (style "
                              "reward only); --clip picks other clips", walk))  # fmt: skip
    heading = CharacterEnvConfig(task=TaskConfig(name="heading"))
    desc = "humanoid walks in a target direction at a target speed (both resampled) in the style of the clip"
    register(_character_entry("humanoid-heading", "target heading", desc, heading))
    location = CharacterEnvConfig(task=TaskConfig(name="location", speed_range=(1.0, 1.0)))
    register(_character_entry("humanoid-location", "target location", "humanoid walks to target locations on the "
                              "ground in the style of the clip", location))  # fmt: skip
    quad = CharacterEnvConfig(character="laikago", clips=("laikago_walk",), action_scale=0.5)
    register(_character_entry("quadruped-imitate", "imitate", "Laikago quadruped imitating laikago_walk (style "
                              "reward only)", quad))  # fmt: skip
    # The third character: Unitree A1, with the Laikago's clips retargeted onto it (ampkit.retarget).
    a1 = CharacterEnvConfig(character="a1", clips=("a1_dog_trot",), action_scale=0.5)
    register(_character_entry("a1-imitate", "imitate", "Unitree A1 imitating dog_trot retargeted from the Laikago "
                              "(a1_dog_trot; style reward only)", a1))  # fmt: skip
    _register_multistyle()
    _register_robust()


def _register_robust() -> None:
    """The robustness recipe for a legged robot (issue 7; after Alvarez et al. 2025).

    A heading task with domain randomisation and safety rewards; its training recipe
    (:mod:`ampkit.train.recipes`) adds the target-speed curriculum and a style weight of 0.45.
    """
    from ampkit.envs.randomization import DomainRandomizationConfig, Range
    from ampkit.envs.safety import SafetyRewardConfig
    from ampkit.envs.tasks import TaskConfig

    rand = DomainRandomizationConfig(
        friction=Range(0.5, 1.25), mass_scale=Range(0.9, 1.1), pd_gain_scale=Range(0.9, 1.1),
        action_delay=(0, 1), push_interval_s=4.0, push_velocity=Range(0.0, 0.3), obs_noise_std=0.01,
    )  # fmt: skip
    # Typical legged-robot weights: each term costs ~0.01-0.1 per step against a task reward <= 1.
    safety = SafetyRewardConfig(torque=1e-5, action_rate=0.01, foot_impact=1e-3, stumble=0.5, foot_clearance=1.0)
    # The heading kernel of legged-robot trackers, exp(-4 e^2): with the paper's exp(-0.25 e^2) a Laikago that
    # stands still earned 0.98 of the full reward at the level-0 speeds and 0.85 at the curriculum's 0.8 m/s
    # (RESULTS, 2026-12-14), so the task never bound; with 4 it earns exp(-2.56) = 0.08 at 0.8 m/s.
    cfg = CharacterEnvConfig(
        character="laikago", clips=("laikago_walk",), action_scale=0.5,
        task=TaskConfig(name="heading", speed_range=(0.1, 0.3), speed_kernel=4.0), randomization=rand,
        safety=safety,
    )  # fmt: skip
    desc = ("Laikago walking to target headings in the style of laikago_walk, with domain randomisation, "
            "safety rewards and a speed curriculum")  # fmt: skip
    register(_character_entry("quadruped-robust", "target heading", desc, cfg))


def _register_multistyle() -> None:
    """Multi-AMP character environments (issue 7)."""
    from ampkit.envs.character_multistyle import CharacterStyle
    from ampkit.envs.tasks import TaskConfig

    # One heading task; each style's target speeds lie around its clip's own net horizontal speed
    # (walk 0.98 m/s, run 3.56, jump 0.60), so that no command asks for another style's pace. Under the
    # paper's kernel exp(-0.25 e^2) standing earns walk 0.57-0.94 and jump 0.78-0.98 of the full heading
    # reward, and in 2 h the humanoid learnt to stand (2026-12-21); with k = 4 (walk, jump) and 1 (run),
    # and first goals that follow the start, it travelled at 1.05-1.17 of each clip's speed, 9 of issue 16's
    # 15 goals (2026-12-24). With the error relative to the target and k = 8 for all three (10% slow earns
    # 0.92 at every speed) it met 14 of 15, run recognised 0.987 (0.785), in 1.36x the env steps (one seed).
    humanoid = CharacterMultiStyleConfig(
        styles=(
            CharacterStyle("walk", ("humanoid3d_walk",), speed_range=(0.5, 1.5), speed_kernel=8.0),
            CharacterStyle("run", ("humanoid3d_run",), speed_range=(2.5, 4.5), speed_kernel=8.0),
            CharacterStyle("jump", ("humanoid3d_jump",), speed_range=(0.3, 1.0), speed_kernel=8.0),
        ),
        switch_prob=0.005,
        task=TaskConfig(name="heading", speed_range=(0.5, 3.5), start_goal_spread=0.5, speed_error="relative"),
    )
    desc = "humanoid with three commanded styles (walk, run, jump; one discriminator each) following target headings"
    register(_character_entry("humanoid-multistyle", "target heading", desc, humanoid))
    # Only laikago_walk ships: walk from the clip, plus a data-free skill (no reference, zero style
    # reward) that learns to follow the heading from the task reward alone. The error is relative to the
    # target with k = 8, as humanoid-multistyle's: under the paper's exp(-0.25 e^2) standing still earned on
    # average 0.965 of the full task reward at these slow speeds (the data-free style has nothing else to
    # earn), under exp(-8 (e / v*)^2) 0.0003 (2026-12-25; not yet trained on this env since).
    quad = CharacterMultiStyleConfig(
        character="laikago",
        styles=(CharacterStyle("walk", ("laikago_walk",)), CharacterStyle("free")),
        switch_prob=0.005,
        action_scale=0.5,
        task=TaskConfig(name="heading", speed_range=(0.1, 0.6), speed_error="relative", speed_kernel=8.0),
    )
    desc = "Laikago with two commanded styles: walk (laikago_walk) and a data-free skill (task reward only)"
    register(_character_entry("quadruped-multistyle", "target heading", desc, quad))
    # motion_imitation's dog mocap (ampkit.motion.formats.dog_json), planted (ampkit.motion.planted): the clips'
    # planted feet slide forward, so their roots travel 1.09 and 1.76 m/s where legs that grip carry 0.83 and
    # 1.40 (on the skating clips trot was recognised 0.69 of the time, on the planted ones 0.86, one seed each:
    # benchmarks/RESULTS.md, 2026-12-23). Target speeds lie around each planted clip's; a data-free style
    # follows slower headings. Headings are rewarded with the robot trackers' exp(-4 e^2), as in
    # quadruped-robust: under the paper's exp(-0.25 e^2) standing still would earn on average 0.84 (pace),
    # 0.61 (trot) and 0.89 (free) of the full task reward at their speeds (humanoid-multistyle, on 0.25, learnt
    # to stand), under exp(-4 e^2) 0.08, 0.00 and 0.25.
    gaits = CharacterMultiStyleConfig(
        character="laikago",
        styles=(
            CharacterStyle("pace", ("dog_pace_planted",), speed_range=(0.61, 1.07)),
            CharacterStyle("trot", ("dog_trot_planted",), speed_range=(1.12, 1.67)),
            CharacterStyle("free", speed_range=(0.3, 1.0)),
        ),
        switch_prob=0.005,
        action_scale=0.5,
        task=TaskConfig(name="heading", speed_range=(0.3, 2.1), speed_kernel=4.0),
    )
    desc = "Laikago with commanded gaits from dog mocap: pace, trot and a data-free style, following target headings"
    register(_character_entry("quadruped-gaits", "target heading", desc, gaits))


_register_characters()
