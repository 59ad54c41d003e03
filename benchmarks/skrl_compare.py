"""ampkit's trainer against skrl 2.1.1's AMP agent on ``humanoid-imitate``, the same wall-clock budget each.

Each run trains one trainer from scratch for ``--minutes`` in a fresh Python process of its own
(``--worker NAME``), so neither inherits the other's allocator, thread pools or caches: run in one
process, ampkit measured 44% slower after skrl than before it, and the 1.23 of an ampkit-first run
fell to 0.79 with skrl first. ``--repeats R`` runs R pairs in alternating order (ampkit, skrl, then
skrl, ampkit, ...), so an even R puts each trainer first equally often. The table has every run, each
trainer's mean and spread of env-steps/s, the ratio ampkit/skrl of the means, and the mean env-steps/s
by position in a pair (first or second), which shows whether any order effect is left. What each run
measures, the settings given to skrl and where skrl's agent cannot match ampkit are in
``benchmarks/compare_runners.py``.

    pip install --no-deps skrl==2.1.1   # benchmark only, not a dependency of ampkit
    .venv/bin/python benchmarks/skrl_compare.py --minutes 5 --repeats 2 --out benchmarks/RESULTS.md

A markdown section is appended to ``--out``; ``--json PATH`` also writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from machine import lscpu_model, uptime  # benchmarks/machine.py (the script's directory)

TRAINERS = ("ampkit", "skrl")


def schedule(trainers: list[str], repeats: int) -> list[tuple[int, str]]:
    """``(pair, trainer)`` in run order: pair ``k`` runs ``trainers`` forwards for even ``k``, backwards for odd."""
    return [(k, name) for k in range(repeats) for name in (trainers if k % 2 == 0 else trainers[::-1])]


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-trainer mean and spread of env-steps/s, the ratio of the means and the means by position in a pair.

    ``runs``: dicts with ``trainer``, ``position`` (0 first in its pair, 1 second) and ``env_steps_per_s``.
    The spread is the sample standard deviation (0 for a single run); ``ratio`` is ampkit's mean over
    skrl's when both ran.
    """
    out: dict[str, Any] = {"trainers": {}, "by_position": {}}
    for name in dict.fromkeys(r["trainer"] for r in runs):
        rates = [r["env_steps_per_s"] for r in runs if r["trainer"] == name]
        sd = statistics.stdev(rates) if len(rates) > 1 else 0.0
        out["trainers"][name] = {"runs": len(rates), "mean": statistics.fmean(rates), "sd": sd}
        for pos in (0, 1):
            at = [r["env_steps_per_s"] for r in runs if r["trainer"] == name and r["position"] == pos]
            if at:
                out["by_position"][f"{name}|{pos}"] = statistics.fmean(at)
    t = out["trainers"]
    out["ratio"] = t["ampkit"]["mean"] / t["skrl"]["mean"] if "ampkit" in t and "skrl" in t else None
    return out


def fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def report(args: argparse.Namespace, meta: dict[str, Any], runs: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    """The markdown section appended to ``--out``."""
    from compare_runners import ENV, NAMES, SKRL_VERSION

    s = meta["settings"]
    lines = [
        f"\n## ampkit vs skrl {SKRL_VERSION} AMP on {ENV}, {args.minutes:g} min of training each, "
        f"{args.repeats} pair(s), each run in its own process ({meta['date']})\n",
        f"Command: `{meta['command']}`  ",
        f"Machine: {meta['cpu']}, {os.cpu_count()} cores; `uptime` before: {meta['uptime_before']}; "
        f"after: {meta['uptime_after']}  ",
        f"Each run from scratch in a fresh process, pairs in alternating order; the recipe's settings "
        f"({s['num_envs']} envs x {s['rollout_steps']} steps, {s['hidden']} networks, {s['epochs']} epochs x "
        f"{s['minibatches']} minibatches, lr {s['lr']:g}, torch threads {s['threads']}, physics threads "
        f"{s['physics_threads']}); skrl's settings and where they differ are in the docstring of "
        "`benchmarks/compare_runners.py`. Setup (env, networks, reference data) is not in the training "
        "time; each stops at the first iteration boundary after the budget.\n",
        "| run | pair | trainer | setup s | train s | iterations | env steps | env-steps/s | mean episode "
        "length, last iteration | mean of the last 10 iterations | load (1 min) before -> after |",
        "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for i, r in enumerate(runs):
        lines.append(
            f"| {i + 1} | {r['pair'] + 1} | {NAMES[r['trainer']]} | {r['setup_s']:.1f} | {r['train_s']:.1f} | "
            f"{r['iterations']} | {r['env_steps']:,} | {r['env_steps_per_s']:.0f} | "
            f"{fmt(r['episode_length_last_iteration'], '.1f')} | "
            f"{fmt(r['episode_length_last_10_iterations'], '.1f')} | {r['load1_before']:.2f} -> "
            f"{r['load1_after']:.2f} |"
        )
    lines += ["", "| trainer | runs | env-steps/s, mean | sd | first in its pair | second in its pair |"]
    lines.append("|---|---:|---:|---:|---:|---:|")
    for name, t in summary["trainers"].items():
        pos = [summary["by_position"].get(f"{name}|{p}") for p in (0, 1)]
        lines.append(
            f"| {NAMES[name]} | {t['runs']} | {t['mean']:.0f} | {t['sd']:.0f} | {fmt(pos[0], '.0f')} | "
            f"{fmt(pos[1], '.0f')} |"
        )
    if summary["ratio"] is not None:
        lines.append(f"\nRatio ampkit/skrl of the mean env-steps/s: **{summary['ratio']:.2f}**")
    return "\n".join(lines) + "\n"


def worker(args: argparse.Namespace) -> None:
    """One trainer's run in this process; its numbers go to ``--json``."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from ampkit.train.recipes import make_config
    from compare_runners import ENV, RUNNERS

    cfg = make_config(ENV, seed=args.seed)
    columns = (TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), TextColumn("{task.fields[info]}"))
    with Progress(*columns) as bar:
        result = RUNNERS[args.worker](cfg, args.minutes * 60.0, bar)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")


def settings(seed: int) -> dict[str, Any]:
    """The recipe's sizes that the report names."""
    from ampkit.train.recipes import make_config
    from compare_runners import ENV, physics_threads

    cfg = make_config(ENV, seed=seed)
    p = cfg.ppo
    return {
        "num_envs": cfg.num_envs,
        "rollout_steps": cfg.rollout_steps,
        "hidden": list(p.actor_hidden),
        "epochs": p.epochs,
        "minibatches": p.minibatches,
        "lr": p.learning_rate,
        "threads": cfg.threads,
        "physics_threads": physics_threads(cfg),
    }


def main() -> None:
    """Run the schedule, one process per run; print the table and append it to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0, help="training wall-clock budget per run")
    ap.add_argument("--trainers", nargs="+", default=list(TRAINERS), choices=TRAINERS)
    ap.add_argument("--repeats", type=int, default=2, help="pairs of runs, in alternating order")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/RESULTS.md")
    ap.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    ap.add_argument("--worker", choices=TRAINERS, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(args)
    if args.repeats < 1:
        ap.error(f"--repeats must be at least 1 (got {args.repeats})")
    meta: dict[str, Any] = {
        "command": shlex.join([".venv/bin/python", "benchmarks/skrl_compare.py", *sys.argv[1:]]),
        "cpu": lscpu_model(),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "uptime_before": uptime(),
        "minutes": args.minutes,
        "settings": settings(args.seed),
    }
    runs: list[dict[str, Any]] = []
    plan = schedule(args.trainers, args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        for i, (pair, name) in enumerate(plan):
            print(f"run {i + 1}/{len(plan)}: {name} (pair {pair + 1})", flush=True)
            path = Path(tmp) / f"run{i}.json"
            cmd = [sys.executable, __file__, "--worker", name, "--minutes", str(args.minutes)]
            subprocess.run([*cmd, "--seed", str(args.seed), "--json", str(path)], check=True)
            position = 0 if not runs or runs[-1]["pair"] != pair else 1
            runs.append({"pair": pair, "position": position, "trainer": name, **json.loads(path.read_text())})
    meta["uptime_after"] = uptime()
    summary = summarise(runs)
    text = report(args, meta, runs, summary)
    print(text)
    with open(args.out, "a") as f:
        f.write(text)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({**meta, "runs": runs, "summary": summary}, indent=2) + "\n")


if __name__ == "__main__":
    main()
