"""The style-weight trade-off on ``quadruped-robust`` at target speeds that make the task bind (issue 16).

``laikago_walk`` travels 0.27 m/s; the trials ask for 0.5-1.0 m/s (``--speeds``), with the curriculum off so
that training and evaluation see the same speeds, and the robot trackers' heading kernel ``exp(-4 e^2)``
(standing still then earns 0.02-0.37 of the full task reward, not 0.78-0.94 as under the paper's 0.25). The
task thus pulls the gait away from the clip: more style weight should buy fidelity with task return, and,
as Alvarez et al. (2025) claim, cost safety. The trials are ``ampkit sweep style-weight`` trials (resumable:
run the same command again to continue; finished ones are reused). They run seed by seed (every weight of
the first seed, then of the next) in the order ``--values`` gives, so that a sweep cut short has the
curve's shape. Each finished trial's ``trial.json`` is also copied under ``--keep`` (committed with the
repository) and copied back into ``--out`` on the next call: a sweep longer than one session goes on in a
fresh checkout. Beside it goes ``curve.json``, the means of the training log's task reward, episode
length, speed, torque, batch style distance and style reward over 40-50%, 80-90% and 90-100% of
training; the reading says which trials had converged (none of the first four moving by more than 5%
over the last tenth; the batch style distance is too noisy for that, and the style reward is the
discriminator's own moving judgement). The section appended to
``--results`` has the sweep's table, its plot (``benchmarks/figures``) and a reading of it:

- the weight with the best task return, the one with the best style fidelity, and the balanced one (largest
  sum of task return and style fidelity, each scaled to 0-1 over the sweep's weights);
- for each safety term and the fall rate, Spearman's rank correlation with the weight over every trial (a
  positive rho for a cost: more style, more of it; ``scipy.stats.spearmanr``, with its p-value);
- the same costs at equal speed along the heading (more style slows the robot, and a slower gait needs
  less torque): each cost's least-squares slope on the weight with the speed held, with its standard error.

Usage (about 10 trials of 30-60 minutes: run alone)::

    .venv/bin/python benchmarks/quadruped_tradeoff.py --values 0.1,0.9,0.5,0.3,0.7 --seeds 0,1 --steps 4000000
    .venv/bin/python benchmarks/quadruped_tradeoff.py ... --partial   # the same arguments: the trials so far
    .venv/bin/python benchmarks/quadruped_tradeoff.py ... --steps 8000000 --extend   # train them on to 8M
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from ampkit.train.sweep import (
    TRIAL_FILE,
    SweepStopped,
    TrialSpec,
    aggregate,
    finished_row,
    plan_trials,
    record_steps,
    run_trial,
    set_aside,
    write_sweep,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line, cpu_times, lscpu_model, stolen_share, uptime  # noqa: E402

ENV = "quadruped-robust"
COSTS = ("fall_rate", "reset_fall_rate", "safety/torque", "safety/action_rate", "safety/foot_impact",
         "safety/stumble", "safety/foot_clearance")  # fmt: skip
"""Costs (higher: less safe) whose trend with the style weight the reading reports: the falls in the clip
episodes and per reset in the task's, and the safety terms' means per step."""


def restore_kept(specs: list[TrialSpec], keep: Path) -> list[str]:
    """Copy each kept ``keep/<trial>/trial.json`` into its trial directory where that has none; returns the names.

    The sweep's own identity check (:func:`ampkit.train.sweep.finished_row`) then refuses a kept trial that
    another sweep (weights, seed, steps, ``--set``) wrote. A directory that holds a set-aside shorter record
    (``trial_<steps>.json``) is a trial being extended: it gets nothing back (its old record would only be set
    aside again).
    """
    done = []
    for sp in specs:
        src, dst = keep / sp.run_dir.name / TRIAL_FILE, sp.run_dir / TRIAL_FILE
        extending = any(sp.run_dir.glob("trial_*.json"))
        if src.is_file() and not dst.is_file() and not extending:
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
            done.append(sp.run_dir.name)
    return done


def keep_shorter(spec: TrialSpec, keep: Path) -> list[Path]:
    """Set aside ``keep/<trial>``'s records of a smaller budget than ``spec``'s; returns their new paths.

    ``trial.json`` and ``curve.json`` become ``trial_<steps>.json`` and ``curve_<steps>.json`` (a trial that
    ``--extend`` trained on); a record of ``spec``'s own budget or a larger one stays.
    """
    rec = keep / spec.run_dir.name / TRIAL_FILE
    if spec.steps is None or not rec.is_file() or (old := record_steps(rec)) >= spec.steps:
        return []
    moved, curve = [set_aside(rec)], rec.with_name(CURVE_FILE)
    if curve.is_file():
        moved.append(curve.with_name(f"{curve.stem}_{old}.json"))
        os.replace(curve, moved[-1])
    return moved


def keep_trial(spec: TrialSpec, keep: Path) -> Path:
    """Copy the finished trial's ``trial.json`` to ``keep/<trial>/``; returns the copy's path."""
    dst = keep / spec.run_dir.name / TRIAL_FILE
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(spec.run_dir / TRIAL_FILE, dst)
    return dst


CURVE_KEYS = ("reward/task", "episode/length", "task/speed_along", "safety/torque", "train/style_distance",
              "reward/style")  # fmt: skip
"""Training-log columns kept per trial (:func:`curve_summary`)."""
PLATEAU_KEYS = CURVE_KEYS[:4]
"""Those that judge convergence: not ``reward/style``, the discriminator's own moving judgement, nor the
batch style distance, which swings 2-3x between logged iterations (52,596 and 144,071 over two tenths of
one trial)."""
PLATEAU_FLOOR = {"task/speed_along": 0.02}
"""Absolute changes (m/s) that count as flat whatever their relative size: a robot that all but stands
(0.017 -> 0.019 m/s over the last tenth of w0.90_s0 at 8M steps, +12%) has stopped changing its speed."""
PLATEAU_MIN_ITERATIONS = 20
"""Fewer logged iterations than this and the tenths of training overlap: no convergence verdict."""
CURVE_FILE = "curve.json"


def curve_summary(metrics: Path, windows: tuple[tuple[float, float], ...] = ((0.4, 0.5), (0.8, 0.9), (0.9, 1.0))
                  ) -> dict[str, Any]:  # fmt: skip
    """Means of :data:`CURVE_KEYS` over ``windows`` (fractions of the log's iterations) of a ``metrics.jsonl``.

    The log is read by :func:`ampkit.eval.plots.read_metrics` (a resumed trial's rewound rows once).
    Returns ``{"iterations": n, "windows": [[lo, hi], ...], "means": {key: [one mean per window]},
    "steps_per_s": mean}``; a key a line lacks is left out of that line's mean.
    """
    import numpy as np

    from ampkit.eval.plots import read_metrics

    cols = read_metrics(metrics)
    n = len(cols["step"])

    def mean(v: np.ndarray) -> float:
        v = v[~np.isnan(v)]
        return float(v.mean()) if v.size else math.nan

    nan = np.full(n, math.nan)
    means = {k: [mean(cols.get(k, nan)[int(lo * n) : max(int(hi * n), int(lo * n) + 1)]) for lo, hi in windows]
             for k in CURVE_KEYS}  # fmt: skip
    return {"iterations": n, "windows": [list(w) for w in windows], "means": means,
            "steps_per_s": mean(cols.get("perf/steps_per_s", nan))}  # fmt: skip


def keep_curve(run_dir: Path, keep: Path) -> Path | None:
    """Write :func:`curve_summary` of ``run_dir``'s training log to ``keep/<trial>/curve.json`` (None: no log)."""
    log = run_dir / "metrics.jsonl"
    if not log.is_file():
        return None
    dst = keep / run_dir.name / CURVE_FILE
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(json.dumps(curve_summary(log), indent=2))
    return dst


def plateau_lines(keep: Path, names: list[str], tol: float = 0.05) -> list[str]:
    """Whether each trial had converged: the change of each :data:`PLATEAU_KEYS` mean from 80-90% to 90-100%.

    A trial is flat where every change is within ``tol`` (relative) or within :data:`PLATEAU_FLOOR`
    (absolute); trials without a kept curve are named.
    """
    flat, moving, missing, short = [], [], [], []
    for name in names:
        path = keep / name / CURVE_FILE
        if not path.is_file():
            missing.append(name)
            continue
        summary = json.loads(path.read_text())
        if summary.get("iterations", PLATEAU_MIN_ITERATIONS) < PLATEAU_MIN_ITERATIONS:
            short.append(name)  # its tenths would share rows (5 rows: both windows are the last one)
            continue
        means = summary["means"]
        change = {k: (v[2] - v[1]) / abs(v[1]) for k, v in means.items()
                  if k in PLATEAU_KEYS and v[1] and math.isfinite(v[1] + v[2])}  # fmt: skip
        moved = {k: c for k, c in change.items()
                 if abs(c) > tol and abs(means[k][2] - means[k][1]) > PLATEAU_FLOOR.get(k, 0.0)}  # fmt: skip
        pick = moved or change
        worst = max(pick, key=lambda k: abs(pick[k]))
        (moving if moved else flat).append(f"{name} ({worst} {change[worst]:+.0%})")
    floors = "".join(f" or within {v:g} ({k})" for k, v in PLATEAU_FLOOR.items())
    lines = [f"- Converged (every logged mean of {', '.join(PLATEAU_KEYS)} within {tol:.0%}{floors} from 80-90% to "
             f"90-100% of training; largest change named): {', '.join(flat) or 'none'}."]  # fmt: skip
    if moving:
        lines.append(f"- Still moving: {', '.join(moving)}.")
    if missing:
        lines.append(f"- No kept training curve: {', '.join(missing)}.")
    if short:
        lines.append(f"- Too short a log to judge (under {PLATEAU_MIN_ITERATIONS} iterations): {', '.join(short)}.")
    return lines


BUDGET_KEYS = ("task/speed_along", "task_return", "style_distance", "safety/torque", "reset_fall_rate")
"""Metrics that :func:`budget_lines` shows at each budget of an extended trial."""


def budget_lines(keep: Path, names: list[str]) -> list[str]:
    """A markdown table of what ``--extend`` changed: each trial's :data:`BUDGET_KEYS` at every kept budget.

    Reads ``keep/<trial>/trial_<steps>.json`` (the shorter budgets) and ``trial.json`` (the current one);
    trials never extended are left out, and so is the table when none was.
    """
    out = []
    for name in names:
        d = keep / name
        shorter = sorted(d.glob("trial_*.json"), key=lambda p: int(p.stem.split("_")[1]))
        for path in [*shorter, d / TRIAL_FILE] if shorter and (d / TRIAL_FILE).is_file() else []:
            data = json.loads(path.read_text())
            row = data["row"]
            cells = [f"{row[k]:.3g}" if isinstance(row.get(k), (int, float)) else "-" for k in BUDGET_KEYS]
            out.append(f"| {name} | {data['trial']['total_steps']:,} | {' | '.join(cells)} |")
    if not out:
        return []
    say = "What the longer budget changed (each extended trial at each budget; the same trial trained on):"
    cols = f"| trial | env steps | {' | '.join(BUDGET_KEYS)} |"
    head = ["", say, "", cols, f"|---|---:|{'---:|' * len(BUDGET_KEYS)}"]
    return [*head, *out, ""]


def seed_major(specs: list[TrialSpec]) -> list[TrialSpec]:
    """``specs`` (weight by weight) reordered seed by seed, the weights of each seed in their given order."""
    seeds = list(dict.fromkeys(sp.seed for sp in specs))
    return sorted(specs, key=lambda sp: seeds.index(sp.seed))


def balanced_weight(rows: list[dict[str, Any]]) -> float:
    """The weight of ``rows`` (one per weight) with the largest sum of task return and style fidelity.

    Each is scaled to 0-1 over the rows (fidelity: the style distance reversed, 1 for the smallest).
    """

    def scaled(vals: list[float]) -> list[float]:
        lo, hi = min(vals), max(vals)
        return [(v - lo) / (hi - lo) if hi > lo else 1.0 for v in vals]

    task = scaled([r["task_return"] for r in rows])
    fidelity = scaled([-r["style_distance"] for r in rows])
    score = [a + b for a, b in zip(task, fidelity, strict=True)]
    return float(rows[score.index(max(score))]["w_style"])


def varying_costs(trials: list[dict[str, Any]]) -> dict[str, list[float]]:
    """``{cost: one value per trial}`` for each of :data:`COSTS` that every trial has and that varies."""
    out = {}
    for k in COSTS:
        vals = [t.get(k) for t in trials]
        if all(isinstance(v, (int, float)) for v in vals) and len(set(vals)) > 1:
            out[k] = [float(v) for v in vals]
    return out


def cost_trends(trials: list[dict[str, Any]]) -> dict[str, tuple[float, float]]:
    """For each of :func:`varying_costs`: (Spearman's rho with w_style, p-value); none if the weight never varies."""
    from scipy.stats import spearmanr

    w = [t["w_style"] for t in trials]
    if len(set(w)) < 2:
        return {}
    out: dict[str, tuple[float, float]] = {}
    for k, vals in varying_costs(trials).items():
        res = spearmanr(w, vals)
        out[k] = (float(res.statistic), float(res.pvalue))
    return out


SPEED = "task/speed_along"
"""The trials' mean speed along the commanded heading: the confound of :func:`speed_adjusted_trends`."""


def speed_adjusted_trends(trials: list[dict[str, Any]]) -> dict[str, tuple[float, float, float]]:
    """For each of :data:`COSTS`: its change per unit style weight at equal speed along the heading.

    Ordinary least squares of the cost on ``[1, speed, w_style]`` over the trials (a faster gait needs more
    torque, and more style slows the robot: the raw rank correlation mixes both). Returns
    ``{cost: (coefficient of w_style, its standard error, two-sided p-value)}`` with ``n - 3`` degrees of
    freedom (Student's t); a cost is left out where a trial lacks it or it never varies, and every cost
    where the three columns are not independent; the standard error and p-value are nan with exactly 3 trials.
    """
    import numpy as np
    from scipy.stats import t as student_t

    out: dict[str, tuple[float, float, float]] = {}
    if len(trials) < 3 or not all(isinstance(t.get(SPEED), (int, float)) for t in trials):
        return out
    x = np.array([[1.0, t[SPEED], t["w_style"]] for t in trials])
    if np.linalg.matrix_rank(x) < 3:
        return out
    xtx_inv = np.linalg.inv(x.T @ x)
    dof = len(trials) - 3
    for k, vals in varying_costs(trials).items():
        y = np.asarray(vals)
        beta = xtx_inv @ x.T @ y
        if dof == 0:
            out[k] = (float(beta[2]), math.nan, math.nan)
            continue
        sigma2 = float(((y - x @ beta) ** 2).sum()) / dof
        se = math.sqrt(sigma2 * xtx_inv[2, 2])
        p = 2.0 * float(student_t.sf(abs(beta[2]) / se, dof)) if se > 0 else (0.0 if beta[2] else 1.0)
        out[k] = (float(beta[2]), se, p)
    return out


def speed_adjusted_lines(trials: list[dict[str, Any]]) -> list[str]:
    """The reading's lines for :func:`speed_adjusted_trends`, with how strongly speed and weight go together."""
    from scipy.stats import pearsonr

    trends = speed_adjusted_trends(trials)
    if not trends:
        return []
    r = float(pearsonr([t["w_style"] for t in trials], [t[SPEED] for t in trials]).statistic)
    lines = [f"- At equal speed along the heading (least squares of each cost on speed and weight over "
             f"{len(trials)} trials; speed and weight correlate at Pearson r {r:+.2f}, so the two effects "
             "separate only as far as the trials' speeds spread at each weight):"]  # fmt: skip
    for k, (b, se, p) in trends.items():
        sig = "no p-value with 3 trials" if math.isnan(p) else "p < 0.05" if p < 0.05 else f"p = {p:.2f}"
        err = "" if math.isnan(se) else f" ± {se / 10:.3g}"
        lines.append(f"  - {k}: {b / 10:+.3g}{err} per +0.1 of style weight ({sig}).")
    return lines


def reading(rows: list[dict[str, Any]], trials: list[dict[str, Any]]) -> list[str]:
    """The markdown lines that say where the optimum lies and whether more style costs safety."""
    best_task = max(rows, key=lambda r: r["task_return"])["w_style"]
    best_style = min(rows, key=lambda r: r["style_distance"])["w_style"]
    lines = [
        f"- Best task return at w_style {best_task:g}; most faithful style (smallest style distance) at "
        f"{best_style:g}; balanced (task return + style fidelity, each scaled 0-1 over the weights) at "
        f"**{balanced_weight(rows):g}** (the seed: 0.4-0.5).",
    ]
    for k, (rho, p) in cost_trends(trials).items():
        verdict = "rises" if rho > 0 else "falls" if rho < 0 else "does not move"  # rho 0: no rank order
        sig = "too few trials for a p-value" if math.isnan(p) else "p < 0.05" if p < 0.05 else f"p = {p:.2f}"
        n = len(trials)
        lines.append(f"- {k} {verdict} with the style weight: Spearman rho {rho:+.2f} over {n} trials ({sig}).")
    return lines + speed_adjusted_lines(trials)


def main() -> None:
    """Run (or resume) the sweep, then append its table, plot and reading to ``--results``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--values", default="0.1,0.9,0.5,0.3,0.7", help="style weights, in the order they train")
    ap.add_argument("--seeds", default="0,1", help="seeds of every weight")
    ap.add_argument("--steps", type=int, default=4_000_000, help="env steps per trial (choose them converged)")
    ap.add_argument("--speeds", default="0.5,1.0", help="target speed range LOW,HIGH in m/s")
    ap.add_argument("--out", default="runs/sweep_quadruped_tradeoff", help="the sweep's -o (resumable)")
    ap.add_argument("--keep", default="benchmarks/data/quadruped_tradeoff", help="where finished trials are kept")
    ap.add_argument("--results", default="benchmarks/RESULTS.md")
    ap.add_argument(
        "--extend",
        action="store_true",
        help="train trials finished with fewer --steps on to --steps from their checkpoints (their shorter "
        "records stay as trial_<steps>.json and curve_<steps>.json)",
    )
    ap.add_argument(
        "--partial",
        action="store_true",
        help="train nothing: report the trials finished so far (a sweep longer than one session)",
    )
    args = ap.parse_args()
    values = [float(v) for v in args.values.split(",")]
    seeds = [int(v) for v in args.seeds.split(",")]
    sets = ("curriculum=none", f"env_config.task.speed_range={args.speeds}")
    load_before, ticks, t0 = uptime(), cpu_times(), time.perf_counter()
    if not all(0.0 <= w <= 1.0 for w in values):
        raise SystemExit(f"--values {args.values}: every style weight must lie in [0, 1] (w_task = 1 - w_style)")
    specs = plan_trials(ENV, values, seeds, args.steps, Path(args.out).absolute(), sets, args.extend)
    keep = Path(args.keep)
    for name in restore_kept(specs, keep):
        print(f"restored finished trial {name} from {keep}")
    rows: dict[Path, dict[str, Any]] = {}
    try:
        for i, sp in enumerate(seed_major(specs), 1):
            if args.partial:
                done = finished_row(sp)
                rows.update({} if done is None else {sp.run_dir: done})
                continue
            print(f"[{i}/{len(specs)}] trial {sp.run_dir.name}: w_style {sp.w}, seed {sp.seed}", flush=True)
            rows[sp.run_dir] = run_trial(sp)
            keep_shorter(sp, keep)
            keep_trial(sp, keep)
            keep_curve(sp.run_dir, keep)
    except SweepStopped as e:
        raise SystemExit(f"{e}; run the same command again to go on") from None
    if not rows:
        raise SystemExit(f"--partial: no finished trial in {args.out} or {keep}")
    trials = sorted(rows.values(), key=lambda r: (r["w_style"], r["seed"]))
    part = f", partial: {len(rows)} of {len(specs)} trials" if len(rows) < len(specs) else ""
    stolen = stolen_share(ticks, cpu_times())
    plot = write_sweep(trials, Path(args.out))
    figs = Path(args.results).parent / "figures"  # benchmarks/figures beside RESULTS.md
    figs.mkdir(exist_ok=True)
    # a partial report names its trial count: a later one the same day keeps the earlier one's plot
    fig = figs / f"quadruped_tradeoff_{datetime.date.today()}{f'_partial_{len(rows)}' if part else ''}.png"
    shutil.copyfile(plot, fig)
    shown = fig.absolute().relative_to(Path.cwd()) if fig.absolute().is_relative_to(Path.cwd()) else fig
    steal = "?" if math.isnan(stolen) else f"{stolen:.0%}"
    lines = [
        f"\n## Style-weight trade-off on {ENV} at binding target speeds ({datetime.date.today()}{part})\n",
        f"Command: `{command_line()}`  ",
        f"Machine: {lscpu_model()}, {os.cpu_count()} cores; `uptime` before: {load_before}; after: {uptime()}; "
        f"CPU time stolen by the hypervisor over the run: {steal}. Wall time of this call "
        f"{(time.perf_counter() - t0) / 60:.1f} min (finished trials reused from `{args.out}`).  ",
        f"Every trial: {' '.join(f'`--set {s}`' for s in sets)} (laikago_walk travels 0.27 m/s), heading "
        f"kernel exp(-4 e^2), {args.steps} env steps; evaluated on the same speeds (deterministic policy, 64 "
        "envs) and in 4 deterministic 10 s episodes from the clip.\n",
        (Path(args.out) / "sweep.md").read_text(),
        f"Plot: `{shown}`.\n",
        *reading(aggregate(trials), trials),
        *plateau_lines(keep, [sp.run_dir.name for sp in specs if sp.run_dir in rows]),  # the finished ones
        *budget_lines(keep, [sp.run_dir.name for sp in specs if sp.run_dir in rows]),
    ]
    append_section(lines, args.results)


if __name__ == "__main__":
    main()
