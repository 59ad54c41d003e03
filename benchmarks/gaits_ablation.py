"""Does a data-free skill cost the other styles anything? A multi-style run against its ``--without`` twin.

The seed's claim: a style learnt from its task reward alone (no clips, no discriminator) does not disrupt
the styles learnt from data. This puts two finished runs of ``benchmarks/quadruped_gaits.py`` side by side
(the full one and its ``--without free`` twin, best trained to the same env steps with ``--steps``) and
tables, for every style both runs have, what the evaluation measured in each and which is better; then
what the data-free style itself does in the full run. Usage::

    .venv/bin/python benchmarks/quadruped_gaits.py --minutes 120 --run-dir runs/bench_quadruped_gaits
    .venv/bin/python benchmarks/quadruped_gaits.py --without free --steps <its env steps> --run-dir RUN
    .venv/bin/python benchmarks/gaits_ablation.py --full runs/bench_quadruped_gaits --without RUN

Both evaluations are copied to ``--keep`` (``benchmarks/data/gaits_ablation/<run name>/``, committed), and
those folders stand in for the runs later: ``--full benchmarks/data/gaits_ablation/<full run name>``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ampkit.eval.figures import save_figure

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line  # noqa: E402

# (label, how to read it from an evaluation and a style's index, "+" if higher is better, "-" if lower is)
METRICS: tuple[tuple[str, str, str], ...] = (
    ("recognised as commanded", "confusion", "+"),
    ("style distance to its reference", "distance", "-"),
    ("DTW pose error (m)", "pose_error_dtw", "-"),
    ("speed ratio", "speed_ratio", "+"),
    ("fall rate (clip episodes)", "fall_rate", "-"),
    ("RSI falls per minute", "falls_per_minute", "-"),
    ("speed along heading / target", "task_speed_ratio", "+"),
    # per step: the 5 s RSI episodes under a command end before the env's 10 s, so no episode return exists
    ("task reward per step", "task_reward_per_step", "+"),
)


def metric(ev: dict[str, Any], s: int, key: str) -> float:
    """Metric ``key`` of style index ``s`` in a ``bench_eval.json`` (``confusion``/``distance``: the diagonals)."""
    if key == "confusion":
        return float(ev["style_confusion"][s][s])
    if key == "distance":
        v = ev["style_distance_matrix"][s][s]
        return float("nan") if v is None else float(v)
    row = ev["per_style"][s]
    return float(row["rsi"][key] if key == "task_reward_per_step" else row[key])


def trained_steps(run_dir: Path) -> int:
    """The env steps a run trained for (the last row of its log, or a kept copy's ``trained_steps``).

    The log is ``bench_metrics.jsonl``; a kept copy (:func:`keep_run`) has none, and its ``bench_eval.json``
    carries the steps.

    SystemExit naming the file if the run has neither (it did not train, or ``run_dir`` is not a run).
    """
    log = run_dir / "bench_metrics.jsonl"
    rows = [ln for ln in log.read_text().splitlines() if ln.strip()] if log.is_file() else []
    if rows:
        return int(json.loads(rows[-1])["step"])
    kept = run_dir / "bench_eval.json"
    if not log.is_file() and kept.is_file() and "trained_steps" in (ev := json.loads(kept.read_text())):
        return int(ev["trained_steps"])
    raise SystemExit(f"{log}: no training log; give the --run-dir of a finished quadruped_gaits.py run")


def keep_run(run_dir: Path, ev: dict[str, Any], steps: int, keep: Path) -> Path:
    """Write ``run_dir``'s evaluation ``ev`` with its ``trained_steps`` to ``keep/<run name>/bench_eval.json``.

    The run directories (checkpoints, logs) live under ``runs/`` and do not outlast the machine; the kept
    copies are committed, and this script takes them for ``--full``/``--without`` in a fresh checkout.
    Returns the copy's path (``run_dir``'s own file when ``run_dir`` is already the kept copy: nothing written).
    """
    dst = keep / run_dir.name / "bench_eval.json"
    if dst.resolve() != (run_dir / "bench_eval.json").resolve():
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_text(json.dumps(ev | {"trained_steps": steps}, indent=2))
    return dst


def load_eval(run_dir: Path) -> dict[str, Any]:
    """A run's ``bench_eval.json``; SystemExit naming it and the fix if it is missing."""
    path = run_dir / "bench_eval.json"
    if not path.is_file():
        raise SystemExit(f"{path}: missing; the run has not been evaluated (run quadruped_gaits.py to its end)")
    return dict(json.loads(path.read_text()))


def _cell(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.3g}"


def ablation_lines(full: dict[str, Any], cut: dict[str, Any], steps: tuple[int, int]) -> list[str]:
    """Markdown: each shared style's metrics with and without the left-out style, then the left-out style's own.

    ``full``/``cut`` are the two runs' evaluations, ``steps`` their env steps (full, cut). The last column says
    whether the full run (with the left-out style) does better on that metric ("same": equal; "-": not measured).
    SystemExit if the cut run has a style the full one lacks (the two are not a run and its twin), or if the two
    standardised their style distances with different spread floors (``style_distance_std_floor``; an evaluation
    without it, from before 2026-12-23, had none: 0), or if their clip episodes set goals differently
    (``eval_goal``; before 2026-12-24: ``task``).
    """
    names, kept = list(full["style_names"]), list(cut["style_names"])
    if not set(kept) < set(names):
        raise SystemExit(f"styles {kept} are not a strict subset of {names}: not a run and its --without twin")
    floor, cut_floor = (float(ev.get("style_distance_std_floor", 0.0)) for ev in (full, cut))
    if floor != cut_floor:
        raise SystemExit(f"the full run's style distances raise each feature's spread to {floor}, the twin's to "
                         f"{cut_floor}: not comparable; evaluate both with the same code (quadruped_gaits.py "
                         "--eval-only --run-dir RUN)")  # fmt: skip
    goals = [ev.get("eval_goal", "task") for ev in (full, cut)]
    if goals[0] != goals[1]:
        raise SystemExit(f"the full run's clip episodes had {goals[0]!r} goals, the twin's {goals[1]!r}: not "
                         "comparable; evaluate both with the same code (quadruped_gaits.py --eval-only "
                         "--run-dir RUN)")  # fmt: skip
    left = [n for n in names if n not in kept]
    same = steps[0] == steps[1]
    lines = [
        f"Full run: {steps[0]:,} env steps, styles {names}; twin without {left}: {steps[1]:,} env steps"
        + (" (equal)." if same else f" (not equal: {steps[1] / steps[0]:.2f} of the full run's)."),
        f"Style distances standardise each feature by its reference spread, raised to at least {floor:g}"
        + (" (not raised: evaluated before 2026-12-23)." if floor == 0 else " (rad, m, m/s, rad/s)."),
        "",
        "| style | metric | with | without | better with? |",
        "|---|---|---:|---:|---|",
    ]
    for n in kept:
        i, j = names.index(n), kept.index(n)
        for label, key, sign in METRICS:
            a, b = metric(full, i, key), metric(cut, j, key)
            verdict = "-" if not (math.isfinite(a) and math.isfinite(b)) else (
                "same" if a == b else "yes" if (a > b) == (sign == "+") else "no")  # fmt: skip
            lines.append(f"| {n} | {label} | {_cell(a)} | {_cell(b)} | {verdict} |")
    lines += ["", "The left-out style itself, in the full run:", "", "| style | metric | value |", "|---|---|---:|"]
    for n in left:
        i = names.index(n)
        for label, key, _ in METRICS[5:]:  # it has no clip: only its task and its falls
            lines.append(f"| {n} | {label} | {_cell(metric(full, i, key))} |")
        top = max(range(len(kept)), key=lambda k: full["style_confusion"][i][names.index(kept[k])])
        share = full["style_confusion"][i][names.index(kept[top])]
        lines.append(f"| {n} | looks most like (reference classifier) | {kept[top]} ({share:.0%}) |")
    return lines


def ablation_figure(full: dict[str, Any], cut: dict[str, Any], title: str) -> Any:
    """One panel per metric: each shared style's value with (left bar) and without (right bar) the left-out style.

    Bars are in the order of the twin's styles; a metric not measured (NaN) draws no bar.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names, kept = list(full["style_names"]), list(cut["style_names"])
    fig, axes = plt.subplots(2, 4, figsize=(13, 5.6))
    x = np.arange(len(kept))
    for ax, (label, key, sign) in zip(axes.flat, METRICS, strict=True):
        with_ = [metric(full, names.index(n), key) for n in kept]
        without = [metric(cut, j, key) for j in range(len(kept))]
        ax.bar(x - 0.2, with_, 0.4, label="with", color="#4c72b0")
        ax.bar(x + 0.2, without, 0.4, label="without", color="#dd8452")
        ax.set_xticks(x, kept)
        top = max((v for v in with_ + without if math.isfinite(v)), default=0.0)
        ax.set_ylim(0.0, 1.15 * top if top > 0 else 1.0)  # all zero (no falls): an empty panel from 0 to 1
        ax.set_title(f"{label} ({'higher' if sign == '+' else 'lower'} is better)", fontsize=9)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", fontsize=9)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 0.94, 1))
    return fig


def main() -> None:
    """Compare ``--full`` with its ``--without`` twin and append the section to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", type=Path, default=Path("runs/bench_quadruped_gaits"), help="the run with every style")
    ap.add_argument("--without", type=Path, default=Path("runs/bench_quadruped_gaits_without_free"),
                    help="its twin trained with quadruped_gaits.py --without STYLE")  # fmt: skip
    ap.add_argument("--out", default="benchmarks/results_multistyle.md")
    ap.add_argument("--keep", type=Path, default=Path("benchmarks/data/gaits_ablation"),
                    help="where both runs' evaluations are copied (committed; either copy's folder is a valid "
                    "--full/--without later)")  # fmt: skip
    args = ap.parse_args()
    full, cut = load_eval(args.full), load_eval(args.without)
    steps = trained_steps(args.full), trained_steps(args.without)
    runs = (args.full, args.without)
    kept = [keep_run(r, ev, n, args.keep) for r, ev, n in zip(runs, (full, cut), steps, strict=True)]
    left = sorted(set(full["style_names"]) - set(cut["style_names"]))
    image = Path(args.out).parent / "figures" / f"gaits_ablation_{args.full.name}_{args.without.name}.png"
    save_figure(ablation_figure(full, cut, f"{args.full.name} against {args.without.name} (without {left})"), image)
    lines = [
        f"\n## A data-free style against its absence ({datetime.date.today()})\n",
        f"Command: `{command_line()}` (runs `{args.full}` and `{args.without}`; single seed each, so a small "
        "difference is within the run-to-run spread).  ",
        *ablation_lines(full, cut, steps),
        "",
        f"Plot: `{image}`. Both evaluations are kept in `{kept[0]}` and `{kept[1]}`.",
    ]
    append_section(lines, args.out)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
