"""Learning per sample and per second of trainer settings, over seeds: the walk benchmark run per variant and seed.

Issue 14 asks that a faster trainer learn as much per sample as before, within noise; one seed per setting
cannot tell (2026-12-24: bfloat16 updates walked between 1.58M and 2.04M env steps, float32 between 1.2M and
1.78M, one run each). This runs ``benchmarks/humanoid_walk.py`` once per variant (``trainer_speed.VARIANTS``)
and seed, one after the other, in an order that alternates within each seed (seed 0: A B, seed 1: B A, ...)
so that the machine's drift falls on every variant alike, and tabulates each variant's mean and spread over
seeds at every evaluation: env steps, pose error, speed ratio, fall rate, and the env steps and minutes of the
first evaluation without a fall. Each run keeps its own directory (``--root``/``VARIANT_sSEED``); a killed
call continues where it stopped (a finished run is not trained again).

    .venv/bin/python benchmarks/walk_variants.py --variants recipe bf16 --seeds 0 1 2 --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line, lscpu_model, uptime  # noqa: E402
from trainer_speed import VARIANTS  # noqa: E402


def run_order(variants: list[str], seeds: list[int]) -> list[tuple[str, int]]:
    """``(variant, seed)`` pairs, seed by seed, the variants' order reversed for every other seed."""
    return [(v, s) for i, s in enumerate(seeds) for v in (variants if i % 2 == 0 else variants[::-1])]


def set_args(overrides: dict[str, Any]) -> list[str]:
    """``--set FIELD=VALUE`` arguments of a variant's overrides, as ``ampkit train --set`` reads them."""

    def text(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, tuple | list):
            return ",".join(text(x) for x in v)
        return "none" if v is None else str(v)

    return [x for k, v in overrides.items() for x in ("--set", f"{k}={text(v)}")]


def first_without_falls(rows: list[dict[str, Any]]) -> tuple[float, float]:
    """``(env steps, minutes)`` of the first evaluation with fall rate 0 in ``rows`` (in order); nan if none."""
    for r in rows:
        if r["fall_rate"] == 0.0:
            return float(r["steps"]), float(r["minutes"])
    return math.nan, math.nan


def mean_sd(values: list[float]) -> str:
    """``mean ± sd`` over seeds (sample sd; ``-`` for nan values, which count as missing)."""
    v = [x for x in values if not math.isnan(x)]
    if not v:
        return "-"
    if len(v) == 1:
        return f"{v[0]:.3g}"
    return f"{np.mean(v):.3g} ± {np.std(v, ddof=1):.2g}"


def variant_rows(name: str, runs: list[list[dict[str, Any]]]) -> list[str]:
    """Markdown rows of one variant: per evaluation index, each quantity's mean ± sd over its seeds' ``runs``."""
    out = []
    for k in range(max(len(r) for r in runs)):
        at = [r[k] for r in runs if len(r) > k]
        cells = [mean_sd([a[key] / (1e6 if key == "steps" else 1.0) for a in at])
                 for key in ("minutes", "steps", "pose_error_dtw", "speed_ratio", "fall_rate")]  # fmt: skip
        out.append(f"| {name} | {len(at)} | " + " | ".join(cells) + " |")
    steps, minutes = zip(*(first_without_falls(r) for r in runs), strict=True)
    never = sum(math.isnan(x) for x in steps)
    out.append(f"| {name}: first without falls | {len(runs) - never} of {len(runs)} | {mean_sd(list(minutes))} | "
               f"{mean_sd([x / 1e6 for x in steps])} | | | |")  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", default=["recipe", "bf16"], choices=list(VARIANTS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--minutes", type=float, default=10.0, help="each run's wall-clock training budget")
    ap.add_argument("--eval-minutes", type=float, default=2.5)
    ap.add_argument("--root", default="runs/walk_variants", help="where each run's directory goes")
    ap.add_argument("--out", default=None, help="a results file to append the section to (default: print only)")
    args = ap.parse_args()
    root, bench = Path(args.root), Path(__file__).resolve().parent / "humanoid_walk.py"
    before, started = uptime(), datetime.datetime.now(datetime.UTC)
    for v, s in run_order(args.variants, args.seeds):
        run = root / f"{v}_s{s}"
        if (run / "walk_section.md").is_file():
            continue  # finished in an earlier call
        sets = set_args(VARIANTS[v])
        cmd = [sys.executable, str(bench), "--minutes", str(args.minutes), "--eval-minutes", str(args.eval_minutes),
               "--seed", str(s), "--run-dir", str(run), "--out", str(run / "walk_section.md"), *sets]  # fmt: skip
        print(f"== {v} seed {s}: {' '.join(cmd)}", flush=True)
        subprocess.run(cmd, check=True)
    lines = [
        f"## Learning per sample over seeds: the walk benchmark per variant ({', '.join(args.variants)}; "
        f"{started:%Y-%m-%d})",
        "",
        f"Command: `{command_line()}`  ",
        f"Machine: {lscpu_model()}; `uptime` before: {before}; after: {uptime()}  ",
        f"Each run: `benchmarks/humanoid_walk.py --minutes {args.minutes:g} --eval-minutes {args.eval_minutes:g}` "
        f"with the variant's `--set`s (`trainer_speed.VARIANTS`), seeds {args.seeds}, in the order "
        f"{', '.join(f'{v}/{s}' for v, s in run_order(args.variants, args.seeds))}. Mean ± sd over seeds.",
        "",
        "| variant | runs | train minutes | env steps (M) | pose error (m) | speed ratio | fall rate |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for v in args.variants:
        runs = [json.loads((root / f"{v}_s{s}" / "bench_evals.json").read_text()) for s in args.seeds]
        lines += variant_rows(v, runs)
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
