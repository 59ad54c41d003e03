"""Trainer throughput, a change against its baseline in the same run (issue 14).

Trains ``--env`` (its recipe) with a run directory, so periodic evaluations, checkpoints and
logging all happen as in ``ampkit train``, once per variant per round; rounds alternate the
variants (A B A B ...) so drift in the machine's speed falls on both. Each variant is a set of
dotted config overrides on top of the recipe. Reports env-steps/s per variant and the ratio of
each to the first, per round and as the mean over rounds.

    .venv/bin/python benchmarks/trainer_speed.py --iterations 30 --rounds 2 --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import statistics
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import torch
from rich.progress import Progress

from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

#: name -> overrides on the recipe. "before" is the trainer of issue 14's profile: fresh reference
#: windows for every discriminator batch and the batch style distance every iteration.
VARIANTS: dict[str, dict[str, Any]] = {
    "before": {"amp.reference_bank": 0, "style_distance_every": 1},
    "recipe": {},
    "recipe+update_threads2": {"update_threads": 2},
}


def lscpu_model() -> str:
    """The CPU model name from ``lscpu``."""
    out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    return next((ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Model name")), "?")


def run_once(env: str, iterations: int, overrides: dict[str, Any], seed: int) -> tuple[float, int]:
    """``(env-steps/s, env steps)`` of ``iterations`` iterations with a run directory."""
    probe = make_config(env)
    cfg = make_config(env, steps=iterations * probe.steps_per_iteration, seed=seed, **overrides)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        tr = Trainer(cfg, Path(d) / "run")  # building the env and the bank counts too
        tr.train(progress=False)
        wall = time.perf_counter() - t0
    return tr.steps / wall, tr.steps


def main() -> None:
    """Run the rounds, print the table and append it to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="humanoid-imitate")
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--out", default="benchmarks/RESULTS.md")
    args = ap.parse_args()
    torch.set_num_threads(1)
    load_before = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    rates: dict[str, list[float]] = {v: [] for v in args.variants}
    steps = 0
    with Progress() as bar:
        task = bar.add_task("rounds x variants", total=args.rounds * len(args.variants))
        for r in range(args.rounds):
            for v in args.variants:
                rate, steps = run_once(args.env, args.iterations, VARIANTS[v], seed=r)
                rates[v].append(rate)
                bar.advance(task)
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    base = args.variants[0]
    cmd = (f"`.venv/bin/python benchmarks/trainer_speed.py --env {args.env} --iterations {args.iterations} "
           f"--rounds {args.rounds} --variants {' '.join(args.variants)}`")  # fmt: skip
    lines = [
        f"\n## Trainer throughput against its baseline ({args.env}, {datetime.date.today()})\n",
        f"Command: {cmd}  ",
        f"Machine: {lscpu_model()}, 2 cores; `uptime` before: {load_before}; after: {load}  ",
        f"Each run: {args.iterations} iterations ({steps} env steps) of the recipe with a run directory "
        "(periodic evaluation, checkpoints, logging included), variants alternating within each round.\n",
        "| variant | overrides on the recipe | env-steps/s per round | mean | ratio to " + base + " (per round) |",
        "|---|---|---|---:|---:|",
    ]
    for v in args.variants:
        ratios = [a / b for a, b in zip(rates[v], rates[base], strict=True)]
        per_round = ", ".join(f"{x:.2f}" for x in ratios)
        lines.append(
            f"| {v} | `{VARIANTS[v] or 'none'}` | {', '.join(f'{x:.0f}' for x in rates[v])} | "
            f"{statistics.mean(rates[v]):.0f} | {statistics.mean(ratios):.2f} ({per_round}) |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    with open(args.out, "a") as f:
        f.write(text)


if __name__ == "__main__":
    main()
