"""Train ``humanoid-imitate`` on walk for a wall-clock budget; DTW pose error and fall rate over time.

Measured in one run, on the same cores:

1. the raw physics rate, immediately before and after training: ``mujoco.mj_step`` of the same
   model on one thread (one MjData), as control steps/s, on the states training simulates
   (reference-state initialisation at random phases of the run's clips, PD targets tracking the
   reference; ``benchmarks/physics_limit.py``); the physical limit is the mean of the two times
   the cores used. The old figure, from the standing default pose (about 8 foot contacts against
   about 2 in walk states, so slower and an understated limit), is printed beside it for one release;
2. training with the environment's default config, with an evaluation every ``--eval-minutes``:
   DTW pose error (m) of a deterministic 10 s episode from the clip's start, whether it fell,
   and the fall rate / episode length of deterministic episodes from reference-state starts.

The trainer's env-steps/s (training time only, evaluations excluded) is reported as a fraction
of the physical limit. A run killed before its end (a session's end) resumes from its last
evaluation when the same command is given again: the budget counts the training time before the
kill, and the evaluation table keeps the rows made then. Usage::

    .venv/bin/python benchmarks/humanoid_walk.py --minutes 15 --out benchmarks/results_humanoid.md
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit.envs.character_env import CharacterEnvConfig
from ampkit.eval.character_eval import EvalConfig
from ampkit.eval.commands import render
from ampkit.eval.plots import learning_curve_figure, read_metrics
from ampkit.eval.render import RenderError
from ampkit.train.config import TrainConfig, parse_set, resolved
from ampkit.train.recipes import make_config
from ampkit.train.rollout import evaluate_run
from ampkit.train.trainer import Trainer

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line, cpu_times, machine_line, uptime  # noqa: E402
from physics_limit import PhysicsLimit, limit_line, mean_limit, physics_limit, run_clips  # noqa: E402
from timed import start_or_resume, train_for_minutes  # noqa: E402


def raw_control_rate(cfg: TrainConfig, seconds: float = 3.0) -> PhysicsLimit:
    """Single-thread control steps/s of the run's model: on RSI states of its clips, and (old) standing."""
    env_cfg = resolved(cfg).env_config
    assert isinstance(env_cfg, CharacterEnvConfig)
    return physics_limit(run_clips(cfg), cfg.env, seconds, seed=cfg.seed, config=env_cfg)  # every --set of the run


def evaluate(trainer: Trainer, seed: int = 4242) -> dict[str, Any]:
    """The full evaluation (``ampkit eval``'s): 8 deterministic 10 s episodes from 4 even and 4 random phases."""
    return evaluate_run(trainer.policy, trainer.cfg, EvalConfig(seed=seed))


def evaluations_until(path: Path, steps: int) -> list[dict[str, Any]]:
    """The evaluation rows of ``path`` (``bench_evals.json``) at or before ``steps`` env steps: a resume's history.

    Raises SystemExit when the file is missing (a checkpoint without the evaluations made beside it).
    """
    if not path.is_file():
        raise SystemExit(f"{path.parent} has a checkpoint but no {path.name}; give another --run-dir to start afresh")
    return [r for r in json.loads(path.read_text()) if r["steps"] <= steps]


def interval_table(path: Path, every_s: float, budget_s: float) -> list[str]:
    """Training statistics averaged over each evaluation interval of training time (markdown rows).

    The iteration that crosses the budget counts in the last interval.
    """
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    last = max(1, math.ceil(budget_s / every_s)) - 1
    for r in rows:
        r["interval"] = min(int(r["train_s"] // every_s), last)
    out = [
        "| train min | env steps | episode length | style reward | disc acc real / fake | env-steps/s |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for k in range(last + 1):
        chunk = [r for r in rows if r["interval"] == k]
        if chunk:

            def m(key: str, c: list[dict[str, float]] = chunk) -> float:
                vals = [r[key] for r in c if key in r]
                return float(np.mean(vals)) if vals else float("nan")

            out.append(
                f"| {k * every_s / 60:.3g}-{(k + 1) * every_s / 60:.3g} | {chunk[-1]['step']} | "
                f"{m('episode/length'):.1f} | {m('reward/style'):.3f} | {m('disc/acc_real'):.2f} / "
                f"{m('disc/acc_fake'):.2f} | {m('perf/steps_per_s'):.0f} |"
            )
    return out


def main() -> None:
    """Run the benchmark and append a section to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="wall-clock training budget")
    ap.add_argument("--eval-minutes", type=float, default=10.0, help="minutes between evaluations")
    ap.add_argument("--run-dir", default="runs/bench_humanoid_walk",
                    help="where the run goes; one killed before its end resumes from its last evaluation (the same "
                    "arguments needed), a finished one writes its section again; a new one starts afresh")  # fmt: skip
    ap.add_argument("--out", default="benchmarks/results_humanoid.md")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a training-config override, as `ampkit train --set` (repeatable)")  # fmt: skip
    args = ap.parse_args()
    cfg = make_config("humanoid-imitate", seed=args.seed, **parse_set(TrainConfig, args.set))
    torch.set_num_threads(cfg.threads)
    limit_before = raw_control_rate(cfg)  # immediately before training, at each evaluation and right after it
    limits = [limit_before]
    cores = os.cpu_count() or 1  # the simulator steps on every core (CharacterEnvConfig.threads = 0)
    run_dir = Path(args.run_dir)
    log, evals = run_dir / "bench_metrics.jsonl", run_dir / "bench_evals.json"
    trainer, spent = start_or_resume(run_dir, cfg, log)  # a run killed after an evaluation goes on from it
    if trainer.steps:
        rows = evaluations_until(evals, trainer.steps)
    else:
        rows = [{"minutes": 0.0, "steps": 0, **evaluate(trainer)}]

    def at_eval(train_s: float) -> None:
        rows.append({"minutes": train_s / 60, "steps": trainer.steps, **evaluate(trainer)})
        evals.write_text(json.dumps(rows, indent=1))
        limits.append(raw_control_rate(cfg))
        trainer.save()  # the checkpoint a killed run resumes from

    start, before = time.perf_counter(), (uptime(), cpu_times())
    train_time = train_for_minutes(trainer, args.minutes, "humanoid walk", args.eval_minutes, at_eval, log=log,
                                   spent=spent)  # fmt: skip
    limit_after = raw_control_rate(cfg)
    wall = time.perf_counter() - start
    rate = trainer.steps / train_time
    limit = mean_limit([*limits, limit_after])
    raw, raw_old = limit.rsi.control_steps_per_s, limit.standing.control_steps_per_s
    curves = learning_curve_figure(read_metrics(run_dir / "bench_metrics.jsonl"), title="humanoid walk benchmark")
    curves.savefig(run_dir / "learning_curves.png", dpi=100)
    try:  # the policy beside the reference; its first frames as PNGs in run_dir/frames
        render(run_dir, run_dir / "policy.mp4", seconds=5.0, num_png=4, progress=False)
        video = f"`{run_dir}/policy.mp4`, first frames `{run_dir}/frames/frame_000.png` ..."
    except RenderError as e:
        video = f"not rendered ({e})"
    lines = [
        f"\n## humanoid walk, {args.minutes:g} min budget ({datetime.date.today()})\n",
        f"Command: `{command_line()}`  ",
        machine_line(*before),
        f"Config: num_envs {cfg.num_envs}, rollout {cfg.rollout_steps}, actor/critic {cfg.ppo.actor_hidden}, "
        f"disc {cfg.amp.hidden}, torch threads {cfg.threads}; wall time {wall / 60:.1f} min incl. evaluations"
        + (f", resumed at {spent / 60:.1f} min of training from its checkpoint.\n" if spent else ".\n"),
        f"Raw physics (one thread, same model, on RSI states of the run's clips, mean of {len(limits) + 1} "
        f"measurements {'at the resume' if spent else 'before'}, during (at each evaluation) and after "
        f"training): {raw:.0f} control steps/s; "
        f"limit on {cores} cores {cores * raw:.0f}/s. Trainer: {rate:.0f} "
        f"env-steps/s = **{rate / (cores * raw):.2f}** of the limit.  ",
        f"Old method (standing default pose, mean ncon {limit.standing.mean_ncon:.1f} against "
        f"{limit.rsi.mean_ncon:.1f} on RSI states), same run: {raw_old:.0f} control steps/s, so "
        f"{rate / (cores * raw_old):.2f} of that (understated) limit.  ",
        limit_line("At the resume" if spent else "Before training", limit_before) + "  ",
        limit_line("After training", limit_after) + "\n",
        f"Learning curves: `{run_dir}/learning_curves.png`; video: {video}.\n",
        "Each row: 8 deterministic 10 s episodes (clip phases 0, 1/4, 1/2, 3/4 and 4 random), early "
        "termination off; mean ± spread over episodes; the clip's own value in brackets; style distance "
        "beside its noise floor (two random halves of reference windows).\n",
        "| train min | env steps | DTW pose error (m) | speed ratio | cadence ratio | foot skate m/s (clip) | "
        "penetration mm (clip) | style distance (floor) | classifier AUC | fall rate | flags |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['minutes']:.1f} | {r['steps']} | {r['pose_error_dtw']:.3f} ± {r['pose_error_dtw_std']:.3f} | "
            f"{r['speed_ratio']:.2f} ± {r['speed_ratio_std']:.2f} | {r['cadence_ratio']:.2f} ± "
            f"{r['cadence_ratio_std']:.2f} | {r['foot_skate']:.3f} ({r['ref_foot_skate']:.3f}) | "
            f"{1e3 * r['penetration']:.1f} ({1e3 * r['ref_penetration']:.1f}) | {r['style_distance']:.1f} "
            f"({r['style_distance_floor']:.2f}) | {r['classifier_auc']:.2f} | {r['fall_rate']:.2f} | "
            f"{'; '.join(r['flags']) or '-'} |"
        )
    lines += ["", *interval_table(run_dir / "bench_metrics.jsonl", 60 * args.eval_minutes, 60 * args.minutes)]
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
