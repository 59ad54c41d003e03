"""``ampkit train``, ``ampkit eval`` and ``ampkit envs``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any

import torch
import tyro

from ampkit.envs import get_env, list_envs
from ampkit.train.config import TrainConfig, with_overrides


def make_config(env: str, steps: int | None = None, seed: int = 0, **overrides: Any) -> TrainConfig:
    """The environment's training defaults with ``steps``, ``seed`` and dotted ``overrides`` applied."""
    entry = get_env(env)
    over: dict[str, Any] = {"env": env, **entry.config_overrides, "seed": seed}
    if steps is not None:
        over["total_steps"] = steps
    over.update(overrides)
    return with_overrides(TrainConfig(), over)  # type: ignore[no-any-return]


def train(
    env: str = "toy-style",
    steps: int | None = None,
    run_dir: Path | None = None,
    seed: int = 0,
    num_envs: int | None = None,
    task_only: bool = False,
    progress: bool = True,
) -> int:
    """Train a policy with AMP on a registered environment, writing checkpoints and TensorBoard logs.

    Args:
        env: registered environment (see `ampkit envs`).
        steps: environment steps to train for (default: the environment's own budget).
        run_dir: where checkpoint.pt, config.json, metrics.jsonl and tb/ go (default runs/ENV).
        seed: random seed; the same seed gives the same parameters.
        num_envs: environments stepped together (default: the environment's own).
        task_only: train without the discriminator (task reward only), as a baseline.
        progress: show the progress bar.
    """
    from ampkit.train.trainer import Trainer

    extra: dict[str, Any] = {"amp.enabled": not task_only}
    if num_envs is not None:
        extra["num_envs"] = num_envs
    cfg = make_config(env, steps, seed, **extra)
    out = run_dir if run_dir is not None else Path("runs") / env
    trainer = Trainer(cfg, out)
    stats = trainer.train(progress=progress)
    print(
        f"trained {trainer.steps} steps on {env}: style distance {stats.get('eval/style_distance', math.nan):.3f}, "
        f"task reward/step {stats.get('reward/task', math.nan):.3f}; checkpoint in {out}"
    )
    return 0


def eval(
    run_dir: Annotated[Path, tyro.conf.Positional],
    json_out: Annotated[bool, tyro.conf.arg(name="json")] = False,
    steps: int | None = None,
    num_envs: int = 64,
    seed: int = 12345,
) -> int:
    """Evaluate a trained run's deterministic policy: style distance, task return, episode length.

    Args:
        run_dir: a directory written by `ampkit train`.
        json_out: print one JSON object instead of a table.
        steps: control steps per environment (default: two episode lengths).
        num_envs: environments to evaluate in parallel.
        seed: seed of the evaluation environments.
    """
    from ampkit.train.checkpoint import load_checkpoint
    from ampkit.train.trainer import build_policy, evaluate_policy

    cfg, state = load_checkpoint(run_dir)
    torch.set_num_threads(cfg.threads)
    env = get_env(cfg.env).make(num_envs, seed)
    policy = build_policy(cfg, env)
    policy.load_state_dict(state["policy"])
    result: dict[str, Any] = {"env": cfg.env, "steps_trained": int(state["steps"]), "amp": cfg.amp.enabled}
    result.update(evaluate_policy(policy, env, steps))
    if json_out:
        print(json.dumps(result))
    else:
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"eval {run_dir}")
        table.add_column("metric")
        table.add_column("value", justify="right")
        for k, v in result.items():
            table.add_row(k, f"{v:.4f}" if isinstance(v, float) else str(v))
        Console().print(table)
    return 0


def envs() -> int:
    """List the registered environments: name, character, task, description."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title="environments")
    for col in ("name", "character", "task", "description"):
        table.add_column(col)
    for e in list_envs():
        table.add_row(e.name, e.character, e.task, e.description)
    Console().print(table)
    return 0
