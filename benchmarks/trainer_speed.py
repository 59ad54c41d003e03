"""Trainer throughput, a change against its baseline in the same run (issue 14).

Builds one trainer per variant of ``--env``'s recipe (each variant a set of dotted config
overrides), each with a run directory, and steps them one iteration each in turn, so drift in the
machine's speed falls on every variant alike. Each step is what ``ampkit train`` does per
iteration: the iteration itself, then the periodic evaluation and the checkpoint when they are due.
Reports env-steps/s per variant (each from its own steps per iteration: ``paper-size`` steps 16x the
recipe's) and the speed-up in env-steps/s over the first variant, both from total times and as the
median of the per-iteration ratios.

    .venv/bin/python benchmarks/trainer_speed.py --iterations 20 --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import torch
from rich.progress import Progress

from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer
from machine import append_section, command_line, cpu_times, machine_line, uptime  # benchmarks/machine.py

#: name -> overrides on the recipe. "before" is the trainer of issue 14's profile: fresh reference
#: windows for every discriminator batch, the batch style distance every iteration and the updates on
#: torch's one thread (the recipe's two update threads came later).
VARIANTS: dict[str, dict[str, Any]] = {
    "before": {"amp.reference_bank": 0, "style_distance_every": 1, "update_threads": None},
    "recipe": {},
    "overlap": {"overlap_updates": True},  # the discriminator's update in a thread beside PPO's
    "rollout": {"overlap_rollout": True},  # the next rollout simulates in a thread during the updates
    "rollout+overlap": {"overlap_rollout": True, "overlap_updates": True},
    "threads1": {"update_threads": None},  # the updates on one core (the recipe runs them on both)
    "hz300": {"env_config.sim_hz": 300.0},  # half the physics substeps (10 per control step, not 20)
    "hz300+rollout": {"env_config.sim_hz": 300.0, "overlap_rollout": True},
    "bf16": {"bf16_updates": True},  # the updates' matrix products in bfloat16 (CPU autocast)
    "disc_beside": {"overlap_discriminator": True},  # the discriminator's update beside the next rollout
    "disc_beside+bf16": {"overlap_discriminator": True, "bf16_updates": True},
    "central_vel": {"env_config.reference_velocity": "central"},  # clip velocities centred on their frames
    # the learner on a GPU (issue 19; benchmarks/device_run.sh), at the recipe's sizes and at the paper's
    "cuda": {"device": "cuda"},
    "paper-size": {
        "num_envs": 4096,
        "ppo.actor_hidden": (1024, 512),
        "ppo.critic_hidden": (1024, 512),
        "amp.hidden": (1024, 512),
    },  # fmt: skip
    "paper-size+cuda": {
        "num_envs": 4096,
        "ppo.actor_hidden": (1024, 512),
        "ppo.critic_hidden": (1024, 512),
        "amp.hidden": (1024, 512),
        "device": "cuda",
    },  # fmt: skip
}


def one_iteration(tr: Trainer) -> None:
    """What ``Trainer.train`` does per iteration: iterate, then the periodic evaluation and checkpoint.

    A rollout that overlaps the update (``overlap_rollout``) is waited for at the end, so its time counts
    in this iteration and no thread of one variant runs while another is timed.
    """
    it = tr.iteration
    stats = tr.iterate()
    if tr.cfg.eval_every and (it + 1) % tr.cfg.eval_every == 0:
        stats.update(tr.periodic_eval())
    if (it + 1) % tr.cfg.checkpoint_every == 0:
        tr.save()
    tr.drain()


def table_rows(times: dict[str, list[float]], steps: dict[str, int], base: str) -> list[str]:
    """One row per variant: env-steps/s, median seconds per iteration and two speed-ups in env-steps/s over ``base``.

    Args:
        times: variant -> seconds of each timed iteration (the same count for every variant, in turn).
        steps: variant -> env steps per iteration (its own ``cfg.steps_per_iteration``).
        base: the variant the speed-ups are over.
    """
    rows = []
    for v, ts in times.items():
        total = sum(ts)
        rate, base_rate = steps[v] * len(ts) / total, steps[base] * len(times[base]) / sum(times[base])
        per_it = [(steps[v] / a) / (steps[base] / b) for a, b in zip(ts, times[base], strict=True)]
        rows.append(
            f"| {v} | `{VARIANTS[v] or 'none'}` | {steps[v]} | {rate:.0f} | {statistics.median(ts):.2f} | "
            f"{rate / base_rate:.3f} | {statistics.median(per_it):.3f} |"
        )
    return rows


def main() -> None:
    """Time the variants, print the table and append it to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="humanoid-imitate")
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--out", default="benchmarks/RESULTS.md")
    args = ap.parse_args()
    torch.set_num_threads(1)
    before = (uptime(), cpu_times())
    times: dict[str, list[float]] = {v: [] for v in args.variants}
    with tempfile.TemporaryDirectory() as d:
        trainers = {}
        for i, v in enumerate(args.variants):
            cfg = make_config(args.env, seed=0, **VARIANTS[v])
            trainers[v] = Trainer(cfg, Path(d) / f"run{i}")
            one_iteration(trainers[v])  # warm-up, not timed
        with Progress() as bar:
            task = bar.add_task("iterations x variants", total=args.iterations * len(args.variants))
            for _ in range(args.iterations):
                for v in args.variants:  # alternating iteration by iteration: drift falls on all alike
                    t0 = time.perf_counter()
                    one_iteration(trainers[v])
                    times[v].append(time.perf_counter() - t0)
                    bar.advance(task)
    steps = {v: trainers[v].cfg.steps_per_iteration for v in args.variants}
    base = args.variants[0]
    lines = [
        f"\n## Trainer throughput against its baseline ({args.env}, {datetime.date.today()})\n",
        f"Command: `{command_line()}`  ",
        machine_line(*before),
        f"One trainer per variant in one process, stepped one iteration each in turn ({args.iterations} timed "
        "iterations each, after one warm-up), with what `train` does per iteration (periodic evaluation every "
        "eval_every, checkpoint every checkpoint_every).\n",
        f"| variant | overrides on the recipe | env steps per iteration | env-steps/s | median s per iteration | "
        f"speed-up over {base} (env-steps/s, total time) | speed-up (median of per-iteration ratios) |",
        "|---|---|---:|---:|---:|---:|---:|",
        *table_rows(times, steps, base),
    ]
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
