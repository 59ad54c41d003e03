"""Training defaults per registered environment (the recipe behind ``ampkit train --env NAME``).

A recipe is a set of dotted :class:`~ampkit.train.config.TrainConfig` overrides, checked against the
config when it is registered; :func:`make_config` applies the environment's recipe, then a preset,
then the caller's overrides. The environments themselves (:mod:`ampkit.envs`) know nothing of training.
"""

from __future__ import annotations

from typing import Any

from ampkit.envs import get_env
from ampkit.envs.curriculum import CurriculumConfig
from ampkit.envs.randomization import Range
from ampkit.train.config import TrainConfig, resolved, with_overrides

RECIPES: dict[str, dict[str, Any]] = {}
"""Environment name -> dotted training-config overrides (see :func:`register_recipe`)."""


def register_recipe(env: str, overrides: dict[str, Any]) -> None:
    """Set the training defaults of environment ``env``; ConfigError (naming the field) if one does not fit."""
    with_overrides(TrainConfig(), overrides)  # validated now, not at the first run
    RECIPES[env] = dict(overrides)


_TOY: dict[str, Any] = {
    "total_steps": 150_000,
    "num_envs": 64,
    "rollout_steps": 32,
    "ppo.actor_hidden": (64, 64),
    "ppo.critic_hidden": (64, 64),
    "ppo.learning_rate": 1e-3,
    "ppo.gamma": 0.95,
    "ppo.init_log_std": -1.0,
    "ppo.learn_std": True,
    "amp.hidden": (64, 64),
    "amp.learning_rate": 1e-3,
    "amp.replay_capacity": 20_000,
}
register_recipe("toy-style", _TOY)
register_recipe("toy-multistyle", _TOY)

# Character environments. Chosen by measurement on the 2-core CPU (benchmarks/results_humanoid.md, issue 6):
# - one torch thread: torch's 2 threads beside MuJoCo's 2 stepping threads oversubscribe the
#   cores (80 env-steps/s vs 1230 with one torch thread, same config, minutes apart);
# - 256 envs x 16 steps and [256, 128] networks: ~2.1k env-steps/s on an idle machine (vs 578
#   with 32 x 32, [512, 256], 2 torch threads; [512, 256] at 256 x 16: ~1.7k/s);
# - a fixed PPO step 1e-4 with value clipping off: approx KL 0.006-0.02 and clip fraction
#   0.08-0.22 per minibatch; the KL-adaptive rule pinned the step at its 1e-5 floor, and value
#   clipping at 0.2 (absolute) held the value fit back while returns are ~20;
# - a learned std from 0.2 (gamma 0.99 for imitation): the only setting of those tried in which
#   episodes lengthened at all in 3 minutes (23 -> 25.5 steps at 350k env steps; fixed std 0.055
#   with gamma 0.95 stayed at ~24.7); gradient penalty 10 and half as many disc updates, since the
#   discriminator reached ~1.0 real / 0.97 fake accuracy within 20 iterations either way.
# - after the armature fix (MJCFConfig.armature; the feet had chattered at ~15 rad/s), a learned std
#   from 0.1 rather than 0.2: mean training episode 56.9 steps at 0.7M env steps against 47.3 (one
#   seed each). Before the fix, lr 3e-4 with the adaptive-KL step, or 8 epochs x 8 minibatches, were
#   within noise of these settings; after it, a std floor of 0.05 in the discriminator's normaliser was.
# The paper's sizes ([1024, 512], fixed std 0.055, step 2e-5) are the `paper` preset (its 4096 envs: --num-envs).
_BASE: dict[str, Any] = {
    "total_steps": 20_000_000,
    "num_envs": 256,
    "rollout_steps": 16,
    "threads": 1,
    # the updates on both cores while the physics threads wait: 1.10x env-steps/s (trainer_speed, 2026-12-20)
    "update_threads": 2,
    "checkpoint_every": 25,
    "eval_every": 25,
    "ppo.actor_hidden": (256, 128),
    "ppo.critic_hidden": (256, 128),
    "ppo.learning_rate": 1e-4,
    "ppo.target_kl": None,
    "ppo.value_clip": None,
    "ppo.epochs": 4,
    "ppo.minibatches": 4,
    "ppo.init_log_std": -2.3,
    "ppo.learn_std": True,
    "amp.hidden": (256, 128),
    "amp.learning_rate": 1e-4,
    "amp.grad_penalty": 10.0,
    "amp.updates_per_ppo_step": 0.5,
    # Reference windows from a bank rewritten 1/16 per iteration (2048 fresh windows) rather than ~12k
    # fresh ones per iteration: drawing them (FK, slerp) was 11% of an iteration (benchmarks/RESULTS.md).
    "amp.reference_bank": 32768,
    "amp.reference_bank_slices": 16,
    "amp.replay_capacity": 50_000,
}
_IMITATE = {**_BASE, "ppo.gamma": 0.99, "amp.w_task": 0.0, "amp.w_style": 1.0}
_TASKS = {**_BASE, "ppo.gamma": 0.99, "amp.w_task": 0.5, "amp.w_style": 0.5}
for _name in ("humanoid-imitate", "quadruped-imitate", "a1-imitate"):
    register_recipe(_name, _IMITATE)
for _name in ("humanoid-heading", "humanoid-location", "humanoid-multistyle", "quadruped-multistyle",
              "quadruped-gaits"):  # fmt: skip
    register_recipe(_name, _TASKS)

# quadruped-robust (issue 7; after Alvarez et al. 2025): a target-speed curriculum and a style weight of 0.45
# (their best trade-off lay at 0.4-0.5). The style reward stays the default -log(1 - D) >= 0, not log_d:
# log D <= 0 makes every step cost reward, and with early termination a young policy then learns to fall as
# early as it can (set amp.reward_kind log_d only beside an alive bonus or without early termination).
_SPEED_CURRICULUM = CurriculumConfig(
    start=Range(0.1, 0.3), end=Range(0.0, 0.8), threshold=150.0, step=0.1, metric="episode/length",
    target="task.speed_range",
)  # fmt: skip
_ROBUST = {**_TASKS, "amp.w_task": 0.55, "amp.w_style": 0.45, "curriculum": _SPEED_CURRICULUM}
register_recipe("quadruped-robust", _ROBUST)


def make_config(
    env: str, steps: int | None = None, seed: int = 0, preset: str | None = None, **overrides: Any
) -> TrainConfig:
    """The environment's training defaults, then a named preset, then ``steps``, ``seed`` and dotted ``overrides``."""
    from ampkit.errors import ConfigError
    from ampkit.train.config import PRESETS

    get_env(env)  # a clear error for an unknown name
    if preset is not None and preset not in PRESETS:
        raise ConfigError(f"--preset {preset!r} is unknown; choose one of {sorted(PRESETS)}")
    over: dict[str, Any] = {"env": env, **RECIPES.get(env, {}), **(PRESETS[preset] if preset else {}), "seed": seed}
    if steps is not None:
        over["total_steps"] = steps
    for key in overrides:  # a whole section given replaces the recipe's and preset's fields of it
        for k in [k for k in over if k.startswith(key + ".")]:
            del over[k]
    over.update(overrides)
    env_over = {k[len("env_config.") :]: over.pop(k) for k in list(over) if k.startswith("env_config.")}
    cfg = with_overrides(TrainConfig(), over)
    if env_over:  # fields of the environment's own config, on top of the registry's (with clips)
        cfg = resolved(cfg)
        cfg = with_overrides(cfg, {"env_config": with_overrides(cfg.env_config, env_over, "env_config.")})
    return cfg  # type: ignore[no-any-return]
