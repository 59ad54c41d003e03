"""A run's training config from its environment's defaults: the recipe behind ``ampkit train --env``."""

from __future__ import annotations

from typing import Any

from ampkit.envs import get_env
from ampkit.train.config import TrainConfig, with_overrides


def make_config(
    env: str, steps: int | None = None, seed: int = 0, preset: str | None = None, **overrides: Any
) -> TrainConfig:
    """The environment's training defaults, then a named preset, then ``steps``, ``seed`` and dotted ``overrides``."""
    from ampkit.errors import ConfigError
    from ampkit.train.config import PRESETS

    entry = get_env(env)
    if preset is not None and preset not in PRESETS:
        raise ConfigError(f"--preset {preset!r} is unknown; choose one of {sorted(PRESETS)}")
    over: dict[str, Any] = {"env": env, **entry.config_overrides, **(PRESETS[preset] if preset else {}), "seed": seed}
    if steps is not None:
        over["total_steps"] = steps
    over.update(overrides)
    return with_overrides(TrainConfig(), over)  # type: ignore[no-any-return]
