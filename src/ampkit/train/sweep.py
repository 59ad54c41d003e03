"""``ampkit sweep style-weight``: the trade-off between style fidelity and the task.

Trains one short run per style weight ``w`` (with ``w_task = 1 - w``, ``w_style = w``), the
same seed and budget for all, evaluates each deterministically (character environments: also the
DTW pose error of a 10 s episode from each clip's start), and writes a table
(``sweep.json``, ``sweep.md``) and a plot (``sweep.png``: style distance and task return
against ``w``). Alvarez et al. (2025) report the best compromise near ``w = 0.4-0.5``.
For environments with safety rewards (``CharacterEnvConfig.safety``) the table also has the
evaluation's mean of each safety term (``safety/torque``, ..., ``safety/reward``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import tyro

from ampkit.errors import ConfigError


def run_sweep(
    env: str, values: Sequence[float], steps: int | None, seed: int, out_dir: Path, progress: bool = True
) -> list[dict[str, Any]]:
    """Train and evaluate one run per style weight; returns one row of metrics per weight."""
    from ampkit.envs import get_env, make_env
    from ampkit.eval.character_eval import EvalConfig
    from ampkit.train.recipes import make_config
    from ampkit.train.rollout import evaluate_run
    from ampkit.train.trainer import Trainer, evaluate_policy

    rows = []
    for w in values:
        if not 0.0 <= w <= 1.0:
            raise ConfigError(f"--values: style weight {w} must lie in [0, 1] (w_task = 1 - w_style)")
        weights: dict[str, Any] = {"amp.w_style": w, "amp.w_task": 1.0 - w}
        cfg = make_config(env, steps=steps, seed=seed, **weights)
        trainer = Trainer(cfg, out_dir / f"w{w:.2f}")
        trainer.train(progress=progress)
        ev = evaluate_policy(trainer.policy, make_env(cfg.env, min(cfg.num_envs, 64), seed + 999))
        if get_env(env).is_character:  # characters: the deterministic phase episodes' numbers
            ev["reset_fall_rate"] = ev.pop("fall_rate")
            ev.update(evaluate_run(trainer.policy, cfg, EvalConfig(phases=2, rsi=2, seed=seed + 999)))
        rows.append({"w_style": w, "w_task": 1.0 - w, "steps": trainer.steps, **ev})
    return rows


def write_sweep(rows: list[dict[str, Any]], out_dir: Path) -> Path:
    """Write ``sweep.json``, ``sweep.md`` and ``sweep.png`` into ``out_dir``; returns the plot's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "sweep.json").write_text(json.dumps(rows, indent=2))
    cols = ["w_style", "pose_error_dtw", "speed_ratio", "cadence_ratio", "style_distance", "style_distance_floor",
            "task_return", "episode_length", "fall_rate"]  # fmt: skip
    cols += sorted({k for r in rows for k in r if k.startswith("safety/")})  # envs with safety rewards
    cols = [c for c in cols if all(c in r for r in rows)]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(f"{r[c]:.3g}" for c in cols) + " |" for r in rows]
    (out_dir / "sweep.md").write_text("\n".join(lines) + "\n")
    w = [r["w_style"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(w, [r["style_distance"] for r in rows], "o-", color="tab:blue")
    ax.set_xlabel("style weight w_style (w_task = 1 - w_style)")
    ax.set_ylabel("style distance to the reference (lower: more faithful)", color="tab:blue")
    ax.set_yscale("log")
    ax2 = ax.twinx()
    ax2.plot(w, [r["task_return"] for r in rows], "s--", color="tab:orange")
    ax2.set_ylabel("task return", color="tab:orange")
    ax.set_title("style-weight trade-off")
    fig.tight_layout()
    path = out_dir / "sweep.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def sweep_style_weight(
    values: str = "0.1,0.3,0.5,0.7,0.9",
    env: str = "toy-style",
    steps: int | None = None,
    seed: int = 0,
    out: Annotated[Path, tyro.conf.arg(aliases=["-o"])] = Path("runs/sweep-style-weight"),
    progress: bool = True,
) -> int:
    """Train short runs at several style weights; write a table and a plot of style fidelity against the task.

    Args:
        values: comma-separated style weights in [0, 1] (w_task = 1 - w_style).
        env: registered environment (see `ampkit envs`).
        steps: environment steps per run (default: the environment's own budget).
        seed: the same seed for every run.
        out: directory for the runs, sweep.json, sweep.md and sweep.png.
        progress: show each run's progress bar.
    """
    try:
        ws = [float(v) for v in values.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--values {values!r}: expected comma-separated numbers, e.g. 0.1,0.5,0.9") from None
    if not ws:
        raise ConfigError("--values is empty: give at least one style weight, e.g. 0.5")
    bad = [w for w in ws if not 0.0 <= w <= 1.0]
    if bad:  # before any run trains, not after the good weights before it
        raise ConfigError(f"--values: style weight {bad[0]} must lie in [0, 1] (w_task = 1 - w_style)")
    if not 0 <= seed <= 2**32 - 1:  # ampkit.train.commands.MAX_SEED (a layer above this module)
        raise ConfigError(f"--seed {seed}: a seed must be a whole number from 0 to {2**32 - 1}")
    try:
        blocked = any(p.exists() and not p.is_dir() for p in (out, *out.parents))
    except OSError as e:  # a name too long to look up
        raise ConfigError(f"-o/--out {out}: {e.strerror or e}") from None
    if blocked:
        raise ConfigError(f"-o/--out {out}: a file stands in its path; give a directory (created if missing)")
    rows = run_sweep(env, ws, steps, seed, out, progress)
    plot = write_sweep(rows, out)
    print((out / "sweep.md").read_text())
    print(f"wrote {out / 'sweep.json'}, {out / 'sweep.md'} and {plot}")
    return 0
