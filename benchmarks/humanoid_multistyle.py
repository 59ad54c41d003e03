"""Train ``humanoid-multistyle`` (walk / run / jump, heading task) for a wall-clock budget; style confusion.

After training with the environment's default config, the deterministic policy is rolled out
under each style command in turn (:func:`ampkit.eval.multistyle.multi_style_metrics`):

- the **confusion matrix** of an independent classifier trained on the reference clips only
  (rows: commanded style, columns: recognised style), with the same classifier's accuracy on
  held-out reference windows as a sanity check of the judge itself;
- the **style-distance matrix**: Fréchet distance of command ``i``'s motion to style ``j``'s reference;
- per style: DTW pose error and fall of a deterministic 10 s episode from its clip's start
  (commanded to that style), and falls per minute, heading speed and task reward per step of RSI episodes.

The trainer's env-steps/s is also reported as a fraction of the physics limit: 2 cores x the
single-thread ``mj_step`` control rate of the same model on RSI states of the three styles' clips,
measured immediately before and after training (``benchmarks/physics_limit.py``; their mean), with
the old standing-pose figure beside it for one release.

``--sweep`` then runs the ``ampkit sweep style-weight`` logic (:func:`ampkit.train.sweep.run_sweep`)
on humanoid-multistyle with short runs and embeds its plot. ``--set FIELD=VALUE`` (repeatable, as in
``ampkit train``) changes the trained config, e.g. ``--set env_config.task.start_goal_spread=0.3``; the
section names every override. Results are appended to ``--out``::

    .venv/bin/python benchmarks/humanoid_multistyle.py --minutes 15 --sweep --sweep-steps 200000
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import torch

from ampkit.eval.character_eval import EvalConfig
from ampkit.eval.fall_rate import fall_rate_interval
from ampkit.eval.latency_plot import save_latency_image
from ampkit.eval.matrix_plot import save_matrix_image
from ampkit.eval.multistyle import multi_style_metrics, nearest_rank, switch_latencies
from ampkit.eval.plots import read_metrics
from ampkit.eval.style_classifier import confusion_matrix, fit_style_classifier
from ampkit.eval.style_speed_plot import save_style_speed_image
from ampkit.eval.style_tenths import style_tenths_lines
from ampkit.train.builders import make_eval_env
from ampkit.train.config import TrainConfig, parse_set, resolved, with_overrides
from ampkit.train.recipes import make_config
from ampkit.train.rollout import HELD_ENVS, HELD_SECONDS, HELD_SETTLE, evaluate_policy, evaluate_run, held_goals
from ampkit.train.trainer import Trainer

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line, cpu_times, machine_line, uptime  # noqa: E402
from multistyle_goals import data_free, goal_lines, p90  # noqa: E402
from physics_limit import limit_line, mean_limit, physics_limit, run_clips  # noqa: E402
from timed import resumed_seconds, resumed_trainer, train_for_minutes  # noqa: E402

ENV = "humanoid-multistyle"
CHECKPOINT_MINUTES = 10.0  # a benchmark killed mid-run (a session's end) resumes from at most this long ago


def without_style(cfg: TrainConfig, name: str) -> TrainConfig:
    """``cfg`` with style ``name`` left out of its multi-style environment (e.g. the ablation of a data-free skill).

    SystemExit naming the environment's styles if it has no style ``name``, or it would leave none with clips.
    """
    ec: Any = resolved(cfg).env_config
    names = [st.name for st in getattr(ec, "styles", ())]
    if name not in names:
        raise SystemExit(f"--without {name}: {cfg.env} has the styles {names}; name one of them")
    styles = tuple(st for st in ec.styles if st.name != name)
    if not any(st.clips for st in styles):
        raise SystemExit(f"--without {name}: no style with clips would be left in {cfg.env}")
    return dataclasses.replace(cfg, env_config=with_overrides(ec, {"styles": styles}))


def bench_config(args: argparse.Namespace) -> TrainConfig:
    """The config the benchmark trains: ``--env``'s recipe with ``--seed``, ``--set`` and ``--without``."""
    if (args.without is not None or args.set) and args.sweep:
        raise SystemExit("--without/--set and --sweep: the sweep trains the registered environment; run them apart")
    if args.set and args.eval_only:
        raise SystemExit("--set and --eval-only: the run is evaluated with the config it trained with; leave out --set")
    cfg = make_config(args.env, seed=args.seed, **parse_set(TrainConfig, args.set))
    return cfg if args.without is None else without_style(cfg, args.without)


def matrix_md(m: list[list[Any]], names: list[str], corner: str) -> list[str]:
    """A square matrix as a markdown table with style names on both axes."""
    lines = [f"| {corner} | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    for name, row in zip(names, m, strict=True):
        cells = ["-" if v is None else f"{v:.3f}" for v in row]  # 3 decimals: 0.8996 is not the 0.9 goal
        lines.append(f"| **{name}** | " + " | ".join(cells) + " |")
    return lines


def judge_accuracy(env: Any, n: int = 1000) -> list[float | None]:
    """Per style, the reference classifier's accuracy on held-out reference windows (None: a data-free style)."""
    clf = fit_style_classifier(env.sample_reference_amp_obs_styles(2000))
    test = env.sample_reference_amp_obs_styles(n)
    cmd = torch.cat([torch.full((n,), s) for s in test])
    m = confusion_matrix(cmd, torch.cat([clf.predict(w) for w in test.values()]), env.num_styles)
    return [float(m[s, s]) if s in test else None for s in range(env.num_styles)]


def switch_row(pair: str, latencies: list[float] | None, fell: float) -> str:
    """One row of the switch table: the latencies' median, 90th percentile and share within 1 s, and ``fell``.

    ``latencies`` are sorted seconds, or None for a switch into a data-free style (dashes).
    """
    if not latencies:
        return f"| {pair} | - | - | - | {fell:.0%} |"
    v = latencies
    return (f"| {pair} | {nearest_rank(v, 0.5):.2f} | {p90(v):.2f} | "
            f"{sum(x <= 1.0 for x in v) / len(v):.0%} | {fell:.0%} |")  # fmt: skip


#: How the per-style clip episodes set their heading goals (:attr:`ampkit.eval.character_eval.EvalConfig.goal`).
EVAL_GOAL = "clip"


def evaluate(trainer: Trainer, seed: int, envs: int, steps: int) -> dict[str, Any]:
    """Confusion and distance matrices; per style, its first clip's deterministic phase episodes and RSI stats."""
    cfg, policy = trainer.cfg, trainer.policy
    env: Any = make_eval_env(cfg, envs, seed)
    out: dict[str, Any] = multi_style_metrics(policy, env, steps=steps)
    out["judge_accuracy"] = judge_accuracy(env)
    # the clip episodes ask for the clip's own heading and speed (EvalConfig.goal): with the training goals the
    # character turns to new headings at random speeds, and its clip numbers measure that (2026-12-24)
    phase = evaluate_run(policy, cfg, EvalConfig(phases=2, rsi=2, seed=seed, classifier=False, goal=EVAL_GOAL))
    out["eval_goal"] = EVAL_GOAL
    out["task_speed_ratio"] = phase.get("task_speed_ratio", float("nan"))
    per_style = []
    nan = float("nan")
    # a data-free style has no clip to be asked for: its counterpart is a goal held straight ahead of the start
    held = held_goals(policy, cfg, seed)
    sampled = held_goals(policy, cfg, seed, deterministic=False)  # as in training: the mean action may differ
    for s in range(env.num_styles):
        clips = (env.clip_style == s).nonzero()  # the style's first clip (a reset there commands its style)
        env.force_style(s)
        ev = evaluate_policy(policy, env, steps)
        by_clip = phase.get("per_clip", {env.lib.clip_names[0]: phase})  # one clip: its numbers are the means
        own = by_clip[env.lib.clip_names[int(clips[0])]] if len(clips) else {}  # none: data-free
        keys = ("pose_error_dtw", "pose_error_dtw_std", "speed_ratio", "cadence_ratio", "foot_cadence_ratio_min",
                "foot_cadence_ratio_max", "fall_rate")  # fmt: skip
        forced = {**rsi_falls(ev, env.num_envs, steps, env.dt),
                  "task_speed_ratio": ev.get("task/speed_along", nan) / ev.get("task/target_speed", nan)}  # fmt: skip
        per_style.append({**{k: own.get(k, nan) for k in keys}, **forced, **held[s], "rsi": ev,
                          "held_sampled_ratio_by_speed": sampled[s]["held_speed_ratio_by_speed"],
                          "held_sampled_fall_rate": sampled[s]["held_fall_rate"]})  # fmt: skip
    env.force_style(None)
    out["per_style"] = per_style
    out.update(switch_latencies(policy, env))  # 2 s under one style, then 3 s after a switch, per ordered pair
    return out


def rsi_falls(ev: dict[str, Any], envs: int, steps: int, dt: float) -> dict[str, Any]:
    """``falls_per_minute``, ``rsi_falls`` (the count) and ``rsi_minutes`` (env-minutes watched) of an RSI window.

    ``ev`` is :func:`ampkit.train.rollout.evaluate_policy`'s output over ``envs`` x ``steps`` control steps of
    ``dt`` seconds; its ``terminations_per_step`` counts every fall, in any episode.
    """
    per_step = ev["terminations_per_step"]
    return {"falls_per_minute": per_step * 60.0 / dt, "rsi_falls": round(per_step * envs * steps),
            "rsi_minutes": envs * steps * dt / 60.0}  # fmt: skip


def train_for(
    trainer: Trainer, minutes: float, log: Path, label: str = ENV, steps: int | None = None, spent: float = 0.0
) -> float:
    """Iterate until ``minutes`` of training time have passed (or ``steps`` env steps); all training seconds.

    A checkpoint is written every ``CHECKPOINT_MINUTES`` of training, so a killed benchmark resumes from there.
    ``spent``: the seconds a resumed run had already trained.
    """
    return train_for_minutes(trainer, minutes, label, log=log, steps=steps, checkpoint_minutes=CHECKPOINT_MINUTES,
                             spent=spent)  # fmt: skip


def train_and_time(
    trainer: Trainer, env: str, minutes: float, seed: int, run_dir: Path, steps: int | None = None
) -> list[str]:
    """Train for ``minutes`` (or to ``steps`` env steps) between two physics-limit measurements; lines on speed.

    A trainer resumed from ``run_dir`` (:func:`resumed_trainer`) goes on from its checkpoint: the training
    seconds it had spent are read from ``run_dir/bench_metrics.jsonl``, and "before" is then the resume.
    """
    clips = run_clips(trainer.cfg)  # all styles' clips, drawn by the pooled weights
    own = resolved(trainer.cfg).env_config  # the styles' clips as trained (--set may replace the registry's)
    log = run_dir / "bench_metrics.jsonl"
    spent = resumed_seconds(log, trainer.steps) if trainer.steps else 0.0
    limit_before = physics_limit(clips, env, seed=seed, config=own)  # immediately before and after training
    train_s = train_for(trainer, minutes, log, env, steps, spent)
    limit_after = physics_limit(clips, env, seed=seed, config=own)
    limit = mean_limit([limit_before, limit_after])
    cores = os.cpu_count() or 1  # the simulator steps on every core
    rate, raw, raw_old = trainer.steps / train_s, limit.rsi.control_steps_per_s, limit.standing.control_steps_per_s
    resumed = f" (resumed at {spent / 60:.1f} min from its checkpoint)" if spent else ""
    return [
        f"Trained {trainer.steps} env steps in {train_s / 60:.1f} min ({rate:.0f} env-steps/s){resumed}.  ",
        f"Raw physics (one thread, same model, RSI states of {list(clips)}, mean of before and after training): "
        f"{raw:.0f} control steps/s; limit on {cores} cores {cores * raw:.0f}/s; trainer "
        f"**{rate / (cores * raw):.2f}** of it. Old method (standing default pose, ncon "
        f"{limit.standing.mean_ncon:.1f} against {limit.rsi.mean_ncon:.1f}): {raw_old:.0f}/s, "
        f"{rate / (cores * raw_old):.2f} of that understated limit.  ",
        limit_line("At the resume" if spent else "Before training", limit_before) + "  ",
        limit_line("After training", limit_after) + "  ",
    ]


def evaluated_again(run_dir: Path, sweep: bool) -> tuple[Trainer, list[str]]:
    """The run in ``run_dir`` at its last checkpoint (``--eval-only``), and the section's line on its training."""
    if sweep:
        raise SystemExit("--eval-only and --sweep: the sweep trains; run it without --eval-only")
    if not (run_dir / "checkpoint.pt").is_file():
        raise SystemExit(f"--eval-only: {run_dir} has no checkpoint.pt; give the --run-dir of a finished benchmark")
    trainer = Trainer.resume(run_dir)
    log = run_dir / "bench_metrics.jsonl"
    rows = [json.loads(ln) for ln in log.read_text().splitlines() if ln.strip()] if log.is_file() else []
    trained = f"{rows[-1]['train_s'] / 60:.1f} min of training" if rows else "training time not logged"
    return trainer, [f"Evaluated again (`--eval-only`): the run in `{run_dir}` at step {trainer.steps} ({trained}).  "]


def media(run_dir: Path, figs: Path, tag: str, names: list[str], ev: dict[str, Any]) -> list[str]:
    """Confusion and distance matrices as images (``figs/<tag>_*.png``), a video per style and of each switch."""
    from ampkit.eval.commands import render
    from ampkit.eval.render import RenderError

    conf = save_matrix_image(figs / f"{tag}_confusion.png", ev["style_confusion"], names, names,
                             f"{tag}: commanded vs recognised")  # fmt: skip
    dist = save_matrix_image(figs / f"{tag}_distance.png", ev["style_distance_matrix"], names, names,
                             f"{tag}: style distance", xlabel="reference", fmt=".3g")  # fmt: skip
    # switch_latencies watches each switch for 90 control steps at 30 Hz: 3 s
    lat = save_latency_image(figs / f"{tag}_switch_latency.png", ev["switch_latency"], 3.0,
                             f"{tag}: switch latency")  # fmt: skip
    out = [f"Images: `{conf}`, `{dist}`, `{lat}` (the switch latencies' distribution).  "]
    path = run_dir / "bench_metrics.jsonl"
    log = read_metrics(path) if path.is_file() else {}
    if any(f"task/{n}/speed_along" in log for n in names):  # logged since 2026-12-24
        speeds = save_style_speed_image(figs / f"{tag}_style_speeds.png", log, names,
                                        f"{tag}: speed / target in training")  # fmt: skip
        out.append(f"Each style's speed towards its goals over its target speed in training: `{speeds}`.  ")
        out += ["\nEach style in training, over the first / middle / last tenth of its iterations (a style still "
                "changing at the end had not converged):\n", *style_tenths_lines(log, names), ""]  # fmt: skip
    # an episode starts at a clip of its style: data-free styles are shown after a switch into them
    data = [n for n, row in zip(names, ev["per_style"], strict=True) if math.isfinite(row["pose_error_dtw"])]
    videos = []
    try:
        for n in data:
            videos.append(run_dir / f"style_{n}.mp4")
            render(run_dir, videos[-1], seconds=10.0, num_png=0, progress=False, style=n)
        for i, a in enumerate(names):
            b = names[(i + 1) % len(names)]
            if a in data and b != a:
                videos.append(run_dir / f"switch_{a}_to_{b}.mp4")
                render(run_dir, videos[-1], seconds=10.0, num_png=0, progress=False, style=a, switch_to=b)
    except RenderError as e:
        return [*out, f"Videos: not rendered ({e})."]
    return [*out, f"Videos (10 s, switches at 5 s): {', '.join(f'`{v}`' for v in videos)}."]


def distance_lines(ev: dict[str, Any], names: list[str]) -> list[str]:
    """Markdown: the style-distance matrix, then each style's distance to its own reference per feature group.

    ``ev`` is a ``bench_eval.json``. Its ``style_distance_std_floor`` (absent before 2026-12-23: no floor) is
    the spread each feature's standardisation was raised to; ``style_distance_groups_by_command`` (absent then
    too) gives the groups, ``None`` for a data-free style ("-").
    """
    floor = float(ev.get("style_distance_std_floor", 0.0))
    raised = f"raised to at least {floor:g} (rad, m, m/s, rad/s)" if floor > 0 else "not raised"
    lines = [
        "\nStyle-distance matrix (Fréchet distance of command i's motion to style j's reference, each feature "
        f"standardised by the reference's spread, {raised}; lower is closer):\n",
        *matrix_md(ev["style_distance_matrix"], names, "commanded \\ reference"),
    ]
    groups = ev.get("style_distance_groups_by_command")
    if not groups:
        return lines
    keys = list(next(g for g in groups if g is not None))
    lines += [
        "\nEach style's distance to its own reference, feature group by feature group (which part of the motion "
        "makes up the diagonal):\n",
        "| style | " + " | ".join(keys) + " |",
        "|---|" + "---:|" * len(keys),
    ]
    for n, g in zip(names, groups, strict=True):
        lines.append(f"| {n} | " + " | ".join("-" if g is None else f"{g[k]:.3g}" for k in keys) + " |")
    return lines


def per_style_lines(ev: dict[str, Any], envs: int, steps: int) -> list[str]:
    """Markdown: per commanded style its clip episodes' numbers and its RSI numbers under the forced command.

    ``ev`` is a ``bench_eval.json``; ``envs x steps`` the RSI window per style. A data-free style (no clip: NaN
    pose error) has "-" in the clip columns. The task reward is per step: the window ends before the episodes.
    """
    goal = ev.get("eval_goal", "task")  # evaluations before 2026-12-24: the training goals
    asked = ("one goal each, the clip's own mean velocity" if goal == "clip" else
             "goals drawn as in training, so they turn to new headings at random speeds")  # fmt: skip
    lines = [
        "\nPer style (commanded): 4 deterministic 10 s episodes from its first clip's phases (0, 1/2 and 2 random; "
        f"early termination off; {asked}; mean ± spread; none for a data-free style), and RSI episodes under the "
        f"forced command ({envs} envs x {steps} steps: falls per minute count every fall (with the count, the "
        "env-minutes and the top of the 95% Poisson interval); the task reward is per step, since episodes outlast "
        "the window). Speed along the commanded heading over the target, all styles, from the clip episodes: "
        f"{ev['task_speed_ratio']:.2f}.\n",
        "| style | DTW pose error (m) | speed ratio | cadence ratio | per foot, lowest-highest | fall rate | "
        "RSI: falls per minute | RSI: speed along heading / target | RSI: task reward per step |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n, r in zip(ev["style_names"], ev["per_style"], strict=True):
        lo, hi = r.get("foot_cadence_ratio_min", math.nan), r.get("foot_cadence_ratio_max", math.nan)
        feet = "-" if math.isnan(lo) else f"{lo:.2f}-{hi:.2f}"  # evaluations before 2026-12-24 lack it
        clip = "| - | - | - | - | -" if data_free(r) else (
            f"| {r['pose_error_dtw']:.3f} ± {r['pose_error_dtw_std']:.3f} | {r['speed_ratio']:.3f} | "
            f"{r['cadence_ratio']:.2f} | {feet} | {r['fall_rate']:.2f}")  # fmt: skip
        lines.append(
            f"| {n} {clip} | {falls_cell(r)} | {r['task_speed_ratio']:.2f} | {r['rsi']['task_reward_per_step']:.3f} |"
        )
    return lines + held_lines(ev)


def falls_cell(row: dict[str, Any]) -> str:
    """A style's RSI falls per minute, with the count, the env-minutes and the 95% Poisson interval's top.

    Evaluations before 2026-12-24 lack the count: the rate alone.
    """
    if "rsi_falls" not in row:
        return f"{row['falls_per_minute']:.2f}"
    rate, _, upper = fall_rate_interval(int(row["rsi_falls"]), float(row["rsi_minutes"]))
    return f"{rate:.2f} ({row['rsi_falls']} in {row['rsi_minutes']:.1f} min; up to {upper:.2f})"


def held_lines(ev: dict[str, Any]) -> list[str]:
    """Markdown: per style, its speed along goals held straight ahead (none for evaluations before 2026-12-24)."""
    rows = ev["per_style"]
    if not all("held_speed_ratio" in r for r in rows):
        return []
    lines = [
        f"\nHeld goals (a data-free style's counterpart of the clip episodes): {HELD_ENVS} deterministic "
        f"{HELD_SECONDS:g} s episodes per style from reference states over the style's own clips and their "
        "phases (all clips for a data-free style), the command "
        "forced, one goal straight ahead of the start at the low end, middle and high end of the style's speeds; "
        f"speed along it over the target from {HELD_SETTLE:g} s on, and the angle between the motion and the goal.\n",
        "| style | target speeds (m/s) | speed ratio per target | mean ± spread | direction error (deg) | falls |",
        "|---|---|---|---:|---:|---:|",
    ]
    for n, r in zip(ev["style_names"], rows, strict=True):
        speeds = " / ".join(f"{v:.2f}" for v in r["held_speeds"])
        ratios = " / ".join(f"{v:.3f}" for v in r["held_speed_ratio_by_speed"])
        lines.append(f"| {n} | {speeds} | {ratios} | {r['held_speed_ratio']:.3f} ± {r['held_speed_ratio_std']:.3f} | "
                     f"{r['held_direction_error_deg']:.0f} | {r['held_fall_rate']:.2f} |")  # fmt: skip
    if all("held_sampled_ratio_by_speed" in r for r in rows):  # evaluations since 2026-12-25
        lines += [
            "\nThe same episodes with the policy's sampled actions, as in training (every other number here is the "
            "mean action's):\n",
            "| style | speed ratio per target, sampled | falls |",
            "|---|---|---:|",
        ]
        for n, r in zip(ev["style_names"], rows, strict=True):
            ratios = " / ".join(f"{v:.3f}" for v in r["held_sampled_ratio_by_speed"])
            lines.append(f"| {n} | {ratios} | {r['held_sampled_fall_rate']:.2f} |")
    return lines


def main(env: str = ENV, doc: str | None = __doc__) -> None:
    """Train, evaluate, optionally sweep, and append a section to ``--out``.

    ``env`` is the default ``--env`` and ``doc`` the calling script's docstring (its first line: the help's).
    """
    ap = argparse.ArgumentParser(description=doc.splitlines()[0] if doc else None)
    ap.add_argument("--env", default=env, help="a multi-style env (quadruped-gaits: benchmarks/quadruped_gaits.py)")
    ap.add_argument("--minutes", type=float, default=15.0, help="wall-clock training budget")
    ap.add_argument("--steps", type=int, default=None,
                    help="a budget of env steps instead of --minutes (e.g. a --without twin at the full run's steps, "
                         "on any machine)")  # fmt: skip
    ap.add_argument("--run-dir", default="runs/bench_humanoid_multistyle",
                    help="where the run goes; one killed before its evaluation resumes from its last checkpoint "
                         f"(written every {CHECKPOINT_MINUTES:g} min of training) with the same arguments")  # fmt: skip
    ap.add_argument("--out", default="benchmarks/results_multistyle.md")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-envs", type=int, default=32,
                    help="environments per evaluation rollout (16 until 2026-12-24)")  # fmt: skip
    ap.add_argument("--eval-steps", type=int, default=1200,
                    help="control steps per commanded style: 21 env-minutes at 32 envs, where no fall bounds the "
                         "rate below 0.17 a minute (300 until 2026-12-24 evening: 5.3 env-minutes, no fall allowed "
                         "up to 0.69, and a run with none there fell 0.31 a minute over 64; 150 before)")  # fmt: skip
    ap.add_argument("--sweep", action="store_true", help="also run the style-weight sweep on humanoid-multistyle")
    ap.add_argument("--sweep-values", default="0.1,0.3,0.5,0.7,0.9")
    ap.add_argument("--sweep-steps", type=int, default=200_000, help="environment steps per sweep run")
    ap.add_argument("--label", default="",
                    help="extra words for the section title, which already names the env, --without and the budget "
                    "(e.g. 'smoke run')")  # fmt: skip
    ap.add_argument("--without", default=None, metavar="STYLE",
                    help="leave this style out (quadruped-gaits --without free: do the other gaits lose by the "
                         "data-free skill?)")  # fmt: skip
    ap.add_argument("--tag", default=None,
                    help="name of the images in benchmarks/figures (default: the env, with _without_STYLE), so that "
                    "a second run does not overwrite the first's")  # fmt: skip
    ap.add_argument("--eval-only", action="store_true",
                    help="evaluate the run in --run-dir (its last checkpoint) again, without training")  # fmt: skip
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override a config field, as in ampkit train (repeatable)")  # fmt: skip
    args = ap.parse_args()
    env = args.env
    cfg = bench_config(args)
    torch.set_num_threads(cfg.threads)
    run_dir = Path(args.run_dir)
    start, before = time.perf_counter(), (uptime(), cpu_times())
    if args.eval_only:
        trainer, trained = evaluated_again(run_dir, args.sweep)
        cfg = trainer.cfg
    else:
        if (run_dir / "bench_eval.json").is_file():
            raise SystemExit(f"{run_dir} holds a finished benchmark run (bench_eval.json); evaluate it again with "
                             "--eval-only, or give another --run-dir")  # fmt: skip
        run_dir.mkdir(parents=True, exist_ok=True)
        trainer = resumed_trainer(run_dir, cfg) if (run_dir / "checkpoint.pt").is_file() else Trainer(cfg, run_dir)
        trained = train_and_time(trainer, env, args.minutes, args.seed, run_dir, args.steps)
    ev = evaluate(trainer, args.seed + 4242, args.eval_envs, args.eval_steps)
    # --eval-only keeps the first evaluation's file
    (run_dir / ("bench_eval_again.json" if args.eval_only else "bench_eval.json")).write_text(json.dumps(ev, indent=2))
    names = ev["style_names"]
    budget = f"{args.steps:,} env-step budget" if args.steps else f"{args.minutes:g} min budget"
    title = f"{env}" + (f" without {args.without}" if args.without else "")
    title += ", " + ("evaluated again" if args.eval_only else budget)
    title += f", {args.label}" if args.label else ""
    judged = ", ".join(f"{n} {a:.2f}" for n, a in zip(names, ev["judge_accuracy"], strict=True) if a is not None)
    overrides = f"; overrides {' '.join(f'`--set {x}`' for x in args.set)}" if args.set else ""
    lines = [
        f"\n## {title} ({datetime.date.today()})\n",
        f"Command: `{command_line()}`  ",
        machine_line(*before),
        f"Env {env}: styles {names}, heading task; num_envs {cfg.num_envs}, rollout {cfg.rollout_steps}, "
        f"actor/critic {cfg.ppo.actor_hidden}, disc {cfg.amp.hidden} per style, w_task/w_style "
        f"{cfg.amp.w_task}/{cfg.amp.w_style}, torch threads {cfg.threads}{overrides}.  ",
        *trained,
        f"Wall time of this call incl. evaluation {(time.perf_counter() - start) / 60:.1f} min.\n",
        f"Confusion matrix (rows: commanded, columns: recognised by a classifier trained on the reference clips "
        f"only; {args.eval_envs} envs x {args.eval_steps} steps per command). Style accuracy "
        f"**{ev.get('style_accuracy', float('nan')):.3f}**; the judge's own accuracy on held-out reference "
        f"windows: {judged}.\n",
        *matrix_md(ev["style_confusion"], names, "commanded \\ recognised"),
        *distance_lines(ev, names),
        *per_style_lines(ev, args.eval_envs, args.eval_steps),
    ]
    lat = {k: sorted(v) for k, v in ev["switch_latency"].items()}
    lines += [
        "\nSwitch latency (all envs under one style for 2 s, then switched mid-episode; seconds until the "
        "reference-trained classifier recognises the new style for 5 steps in a row, at the end of the first of "
        "them; inf: no such run of 5 fits in the 3 s watched after the switch (the latest latency that can be read "
        "is 2.87 s), or the episode ended first; none into a data-free style; percentiles by "
        "nearest rank): "
        f"median {ev['latency_median']:.2f} s, 90th percentile {ev['latency_p90']:.2f} s, "
        f"{ev['within_1s']:.0%} within 1 s. Falls: the share of envs that fell within 3 s of the switch, "
        f"{ev['switch_falls']:.0%} over all switches.\n",
        "| switch | median s | 90th percentile s | within 1 s | fell within 3 s |",
        "|---|---:|---:|---:|---:|",
        *(switch_row(k, lat.get(k), fell) for k, fell in ev["switch_fall_rate"].items()),
    ]
    lines += ["", *goal_lines(ev)]
    tag = args.tag or env + (f"_without_{args.without}" if args.without else "")  # the full env's images stay
    lines += ["", *media(run_dir, Path(args.out).parent / "figures", tag, names, ev)]
    if args.sweep:
        from ampkit.train.sweep import run_sweep, write_sweep

        values = [float(v) for v in args.sweep_values.split(",")]
        sweep_dir = run_dir / "sweep"
        t0 = time.perf_counter()
        rows = run_sweep(env, values, args.sweep_steps, args.seed, sweep_dir)
        plot = Path(args.out).parent / "sweep_style_weight_multistyle.png"
        shutil.copyfile(write_sweep(rows, sweep_dir), plot)
        lines += [
            f"\nStyle-weight sweep (`ampkit sweep style-weight` logic on {env}, {args.sweep_steps} env steps per "
            f"weight, {(time.perf_counter() - t0) / 60:.1f} min in all); plot: `{plot}`\n",
            (sweep_dir / "sweep.md").read_text(),
            f"![style-weight sweep]({plot.name})",
        ]
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
