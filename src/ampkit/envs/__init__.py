"""Environments: the VecEnv contract, a registry by name, and the registered environments.

To add an environment, call :func:`register` with an :class:`EnvEntry` (usually at the bottom of
this file): a factory ``make(num_envs, seed) -> VecEnv`` and, for character environments, its
config. Nothing here is about training: the training defaults that suit each environment live in
:mod:`ampkit.train.recipes`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ampkit.envs.vec_env import VecEnv
from ampkit.errors import ConfigError


@dataclass(frozen=True)
class EnvEntry:
    """A registered environment."""

    name: str
    """Registry name, used as ``ampkit train --env NAME``."""
    character: str
    """The character it simulates (``point`` for toy environments)."""
    task: str
    """Short task name."""
    description: str
    """One line for ``ampkit envs``."""
    make: Callable[[int, int], VecEnv]
    """``make(num_envs, seed)`` builds the environment."""
    env_config: Any = None
    """The environment's own config (a :class:`ampkit.envs.character_env.CharacterEnvConfig`) that
    :func:`make_env` overrides field by field; None for environments without one."""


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


def make_env(name: str, num_envs: int, seed: int, **overrides: Any) -> VecEnv:
    """Build registered environment ``name``; ``overrides`` replace fields of its ``env_config`` (e.g. ``clips``)."""
    entry = get_env(name)
    if not overrides:
        return entry.make(num_envs, seed)
    if entry.env_config is None:
        raise ConfigError(f"--env {name!r} takes no environment options (got {sorted(overrides)})")
    import dataclasses

    names = {f.name for f in dataclasses.fields(entry.env_config)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise ConfigError(f"--env {name!r} has no option(s) {bad}; choose from {sorted(names)}")
    return _character_env(num_envs, seed, dataclasses.replace(entry.env_config, **overrides))


def _character_env(num_envs: int, seed: int, cfg: Any) -> VecEnv:
    """The physics environment of a character config: multi-style for a CharacterMultiStyleConfig."""
    from ampkit.envs.character_env import CharacterEnv
    from ampkit.envs.character_multistyle import CharacterMultiStyleConfig, CharacterMultiStyleEnv

    if isinstance(cfg, CharacterMultiStyleConfig):
        return CharacterMultiStyleEnv(num_envs, seed, cfg)
    return CharacterEnv(num_envs, seed, cfg)


def _make_toy(num_envs: int, seed: int) -> VecEnv:
    from ampkit.envs.toy_style import ToyStyleEnv

    return ToyStyleEnv(num_envs, seed)


register(
    EnvEntry(
        name="toy-style",
        character="point",
        task="reach goals",
        description="2D point reaching goals; its reference motion zig-zags at a steady speed (learns in ~1 min)",
        make=_make_toy,
    )
)


def _make_toy_multistyle(num_envs: int, seed: int) -> VecEnv:
    from ampkit.envs.toy_multistyle import ToyMultiStyleConfig, ToyMultiStyleEnv

    return ToyMultiStyleEnv(num_envs, seed, ToyMultiStyleConfig(switch_prob=0.01))


register(
    EnvEntry(
        name="toy-multistyle",
        character="point",
        task="reach goals",
        description="toy-style with two commanded styles (zig-zag, straight glide): Multi-AMP, one prior per style",
        make=_make_toy_multistyle,
    )
)


def _character_entry(name: str, task: str, description: str, cfg: Any) -> EnvEntry:
    def make(num_envs: int, seed: int) -> VecEnv:
        return _character_env(num_envs, seed, cfg)

    return EnvEntry(name, cfg.character, task, description, make, cfg)


def _register_characters() -> None:
    from ampkit.envs.character_env import CharacterEnvConfig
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
    _register_multistyle()
    _register_robust()


def _register_robust() -> None:
    """The robustness recipe for a legged robot (issue 7; after Alvarez et al. 2025).

    A heading task with domain randomisation and safety rewards; its training recipe
    (:mod:`ampkit.train.recipes`) adds the target-speed curriculum and a style weight of 0.45.
    """
    from ampkit.envs.character_env import CharacterEnvConfig
    from ampkit.envs.randomization import DomainRandomizationConfig, Range
    from ampkit.envs.safety import SafetyRewardConfig
    from ampkit.envs.tasks import TaskConfig

    rand = DomainRandomizationConfig(
        friction=Range(0.5, 1.25), mass_scale=Range(0.9, 1.1), pd_gain_scale=Range(0.9, 1.1),
        action_delay=(0, 1), push_interval_s=4.0, push_velocity=Range(0.0, 0.3), obs_noise_std=0.01,
    )  # fmt: skip
    # Typical legged-robot weights: each term costs ~0.01-0.1 per step against a task reward <= 1.
    safety = SafetyRewardConfig(torque=1e-5, action_rate=0.01, foot_impact=1e-3, stumble=0.5, foot_clearance=1.0)
    cfg = CharacterEnvConfig(
        character="laikago", clips=("laikago_walk",), action_scale=0.5,
        task=TaskConfig(name="heading", speed_range=(0.1, 0.3)), randomization=rand, safety=safety,
    )  # fmt: skip
    desc = ("Laikago walking to target headings in the style of laikago_walk, with domain randomisation, "
            "safety rewards and a speed curriculum")  # fmt: skip
    register(_character_entry("quadruped-robust", "target heading", desc, cfg))


def _register_multistyle() -> None:
    """Multi-AMP character environments (issue 7)."""
    from ampkit.envs.character_multistyle import CharacterMultiStyleConfig, CharacterStyle
    from ampkit.envs.tasks import TaskConfig

    # One heading task for all styles (as in Multi-AMP: the command picks the style, not the goal);
    # target speeds span walk (1.0 m/s in the clip), jump (0.6) and run (3.6).
    humanoid = CharacterMultiStyleConfig(
        styles=(
            CharacterStyle("walk", ("humanoid3d_walk",)),
            CharacterStyle("run", ("humanoid3d_run",)),
            CharacterStyle("jump", ("humanoid3d_jump",)),
        ),
        switch_prob=0.005,
        task=TaskConfig(name="heading", speed_range=(0.5, 3.5)),
    )
    desc = "humanoid with three commanded styles (walk, run, jump; one discriminator each) following target headings"
    register(_character_entry("humanoid-multistyle", "target heading", desc, humanoid))
    # Only laikago_walk ships: walk from the clip, plus a data-free skill (no reference, zero style
    # reward) that learns to follow the heading from the task reward alone.
    quad = CharacterMultiStyleConfig(
        character="laikago",
        styles=(CharacterStyle("walk", ("laikago_walk",)), CharacterStyle("free")),
        switch_prob=0.005,
        action_scale=0.5,
        task=TaskConfig(name="heading", speed_range=(0.1, 0.6)),
    )
    desc = "Laikago with two commanded styles: walk (laikago_walk) and a data-free skill (task reward only)"
    register(_character_entry("quadruped-multistyle", "target heading", desc, quad))


_register_characters()


def to_gymnasium(env: VecEnv, action_bound: float = 1.0) -> Any:
    """``env`` as a ``gymnasium.vector.VectorEnv`` (see :mod:`ampkit.envs.gym_adapter`)."""
    from ampkit.envs.gym_adapter import to_gymnasium as _to_gym

    return _to_gym(env, action_bound)


__all__ = ["EnvEntry", "VecEnv", "get_env", "list_envs", "make_env", "register", "to_gymnasium"]
