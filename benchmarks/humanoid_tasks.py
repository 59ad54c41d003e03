"""Style with tasks (the AMP paper's Table 1) on 2 CPU cores: heading and location in the style of walk, or walk + run.

Variants (``--variants``; each trains for ``--minutes`` of training time with the env's recipe):

- ``heading-walk``: ``humanoid-heading`` on walk, target speeds 0.5-1.5 m/s;
- ``heading-walkrun``: on walk + run, target speeds 1-4 m/s (the clips move at 1.0 and 3.6 m/s);
- ``location-walkrun``: ``humanoid-location`` on walk + run with the env's one minimum approach speed
  ``v*`` of 1 m/s (the policy observes the target's position only, so a speed drawn per goal would be
  a term of its reward it cannot see; the 2026-12-21 hour with 1-4 m/s learned nothing of the task);
- ``heading-walkrun-taskonly``: as ``heading-walkrun`` without the style reward (the seed's claim (i):
  a task-only policy solves the task in a clearly worse style).

Heading variants also get a video of a scripted 12 s episode in which the goal turns twice (the goal as a
green arrow, commanded against achieved velocity plotted beside the view) and that plot as a figure.

Evaluation, per commanded speed band (``--bands``): deterministic 10 s episodes from the clips' phases
with every target speed drawn inside the band (a variant with one fixed speed has that one band), early
termination off. Per band: the normalised task return as the paper defines it (mean per-step task reward,
0-1) beside what scripted point movers score on the same goals (standing still, and obeying: moving
straight at the commanded speed, :mod:`ampkit.eval.task_bounds`) and the share of the way between them,
the fall rate, the speed ratio (speed along the commanded direction over the target) and the style
distance of the motion to each clip's reference windows beside that clip's noise floor (two random halves
of its own windows). The clip that matches the band is walk below 2 m/s and run above. The settled speed
ratio, per start clip, is the speed ratio over the last 3 s of the episodes started from that clip (does
a run start keep running?).
Rows go to ``--out``; ``--evaluate`` re-reads the variants' existing runs and prints them instead. Usage::

    .venv/bin/python benchmarks/humanoid_tasks.py --variants heading-walk --minutes 60
    .venv/bin/python benchmarks/humanoid_tasks.py --variants heading-walkrun \
        --set env_config.task.start_goal_spread=0.5 --tag startspeed   # a changed recipe, its own rows
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit.eval.episodes import run_episodes, start_times
from ampkit.eval.metrics import STD_FLOOR, style_distance, style_distance_floor
from ampkit.eval.task_bounds import task_bounds
from ampkit.features import library_windows
from ampkit.train.config import TrainConfig, parse_set, resolved
from ampkit.train.recipes import make_config
from ampkit.train.rollout import character_config, eval_env_for
from ampkit.train.trainer import Trainer

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, lscpu_model  # noqa: E402
from timed import start_or_resume, train_for_minutes  # noqa: E402

WALK, RUN = "humanoid3d_walk", "humanoid3d_run"
#: name -> (env, clips, target speed range, style reward on)
VARIANTS: dict[str, tuple[str, tuple[str, ...], tuple[float, float], bool]] = {
    "heading-walk": ("humanoid-heading", (WALK,), (0.5, 1.5), True),
    "heading-walkrun": ("humanoid-heading", (WALK, RUN), (1.0, 4.0), True),
    "location-walkrun": ("humanoid-location", (WALK, RUN), (1.0, 1.0), True),
    "heading-walkrun-taskonly": ("humanoid-heading", (WALK, RUN), (1.0, 4.0), False),
}
PAPER = {"heading-walk": 0.46, "heading-walkrun": 0.63, "location-walkrun": 0.63}  # the paper's returns (its sets)


def short(clip: str) -> str:
    """A clip's name without the character prefix (``humanoid3d_walk`` -> ``walk``)."""
    return clip.removeprefix("humanoid3d_")


def variant_config(name: str, seed: int, extra: dict[str, Any] | None = None) -> TrainConfig:
    """The training config of a variant: the env's recipe, its clips, speeds and style switch.

    ``extra``: dotted overrides (as ``ampkit train --set``) applied before the variant's speed range.
    """
    env, clips, speeds, style = VARIANTS[name]
    cfg = resolved(make_config(env, seed=seed, clips=clips, **{"amp.enabled": style, **(extra or {})}))
    ec = character_config(cfg)
    task = dataclasses.replace(ec.task, speed_range=speeds)
    return dataclasses.replace(cfg, env_config=dataclasses.replace(ec, task=task))


#: The settled speed ratio is measured over each episode's last SETTLED_SECONDS.
SETTLED_SECONDS = 3.0


def speed_ratio(eps: list[Any], last: int | None = None) -> float:
    """Mean speed along the commanded direction over the mean target speed of episodes ``eps``.

    With ``last``: over each episode's last ``last`` steps only.
    """
    frames = slice(-last, None) if last else slice(None)
    along = torch.cat([ep.task_speed[frames] for ep in eps]).mean()
    return float(along / torch.cat([ep.target_speed[frames] for ep in eps]).mean())


def band_eval(policy: Any, cfg: TrainConfig, band: tuple[float, float], per_clip: int = 8, seed: int = 4242) -> dict:
    """Deterministic 10 s episodes with target speeds in ``band``; task return, falls, speed ratio, distances.

    ``settled_speed_ratio_from_<clip>``: the speed ratio over the last SETTLED_SECONDS of the episodes that
    started from that clip (does a run start keep running?).
    """
    n_clips = len(character_config(cfg).clips)
    env = eval_env_for(cfg, n_clips * per_clip, 10.0, seed)
    env.task.set_speed_bounds(torch.arange(env.num_envs), torch.tensor(band).repeat(env.num_envs, 1))
    g = torch.Generator().manual_seed(seed)
    clips, times = start_times(env.lib.clip_duration, per_clip // 2, per_clip - per_clip // 2, g)
    eps = run_episodes(policy, env, clips, times, round(10.0 / env.dt))
    feats = torch.cat([ep.amp_obs for ep in eps]).double()
    out: dict[str, Any] = {
        "band": list(band),
        "task_return": float(np.mean([float(ep.task_rewards.mean()) for ep in eps])),
        "fall_rate": float(np.mean([ep.fell for ep in eps])),
        "speed_ratio": speed_ratio(eps),
    }
    n, last = feats.shape[0], round(SETTLED_SECONDS / env.dt)
    for c, name in enumerate(env.lib.clip_names):
        started_here = [ep for ep, k in zip(eps, clips.tolist(), strict=True) if k == c]
        out[f"settled_speed_ratio_from_{name}"] = speed_ratio(started_here, last)
        ids = torch.full((3 * n,), c)
        ref = library_windows(env.lib, env.spec, ids, env.lib.sample_times(ids, g), env.cfg.history, env.dt)
        ref = ref.reshape(3 * n, -1).double()
        out[f"distance_{name}"] = style_distance(feats, ref[:n], floor=STD_FLOOR, scale_from=ref[n:])
        out[f"floor_{name}"] = style_distance_floor(ref[n:], n, g, floor=STD_FLOOR)
    return out


def train_for(cfg: TrainConfig, label: str, minutes: float, run_dir: Path) -> tuple[Trainer, float]:
    """Train ``cfg`` for ``minutes`` of training time (a progress bar); the trainer and the seconds spent.

    A checkpoint is written every 10 minutes of training; a run killed before its end (the same ``cfg`` in the
    same ``run_dir``) goes on from the last one, its budget counting the seconds trained before the kill
    (logged in ``run_dir/bench_metrics.jsonl``); a finished one trains no more.
    """
    torch.set_num_threads(cfg.threads)
    log = run_dir / "bench_metrics.jsonl"
    trainer, spent = start_or_resume(run_dir, cfg, log)
    spent = train_for_minutes(trainer, minutes, label, every_minutes=10.0, at_every=lambda _s: trainer.save(),
                              log=log, spent=spent)  # fmt: skip
    return trainer, spent


#: The heading video's goals per variant (SECONDS:DEGREES:SPEED), inside the variant's speeds.
VIDEO_TARGETS = {"heading-walk": "0:0:1.0,4:90:1.0,8:-45:1.4", "heading-walkrun": "0:0:1.5,4:90:3.5,8:-45:1.5"}


def heading_media(trainer: Trainer, name: str, seed: int, figs: Path, run_dir: Path, label: str) -> list[str]:
    """The heading video (goal arrow, velocity plot beside it) and the plot as a figure; lines for RESULTS.

    ``label`` names the figure and titles the video (the variant's name, with its ``--tag``).
    """
    from ampkit.eval.render import RenderError
    from ampkit.train.task_episode import heading_episode, parse_targets, segment_summary, write_heading_video

    targets = VIDEO_TARGETS.get(name.removesuffix("-taskonly"))
    if targets is None:
        return []
    goals = parse_targets(targets)
    ep = heading_episode(trainer.policy, trainer.cfg, 12.0, goals)
    video = run_dir / "heading.mp4"
    try:
        _, plot = write_heading_video(ep, "humanoid", video, progress=False, title=f"{label}: {targets}")
    except RenderError as e:
        return [f"No video ({e})."]
    figure = figs / f"tasks_{label}_s{seed}_velocity.png"
    figure.write_bytes(plot.read_bytes())
    lines = [
        f"\nScripted goals `{targets}` (s:deg:m/s), 12 s from the walk clip's start: video `{video}`, "
        f"plot `benchmarks/figures/{figure.name}`. Per goal, from 1.5 s after it is set:\n",
        "| goal | speed along it (m/s) | speed ratio | direction error (deg) |",
        "|---|---:|---:|---:|",
    ]
    for g in segment_summary(ep, goals):
        lines.append(f"| {g['at']:g} s: {g['direction']:g} deg at {g['speed']:g} m/s | {g['speed_along']:.2f} | "
                     f"{g['speed_ratio']:.2f} | {g['direction_error']:.0f} |")  # fmt: skip
    return lines


def main() -> None:
    """Train and evaluate each variant; append a table per variant to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--bands", default="0.5-1.0,1.0-1.5,1.5-2.0,2.0-3.0,3.0-4.0")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--run-root", default="runs/humanoid_tasks")
    ap.add_argument("--out", default="benchmarks/RESULTS.md")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="a training-config override on every variant, as ampkit train --set (needs --tag)",
    )
    ap.add_argument("--tag", default="", help="appended to the variant's name in files and RESULTS (with --set)")
    ap.add_argument(
        "--evaluate", action="store_true", help="no training: evaluate the variants' runs in --run-root, print the rows"
    )
    args = ap.parse_args()
    if bool(args.set) != bool(args.tag):
        ap.error("--set and --tag go together: --tag names the changed variant (e.g. --tag startspeed)")
    extra = parse_set(TrainConfig, args.set)
    set_arg = "".join(f" --set {s}" for s in args.set) + (f" --tag {args.tag}" if args.tag else "")
    bands = [tuple(float(x) for x in b.split("-")) for b in args.bands.split(",")]
    figs = Path(__file__).resolve().parent / "figures"
    bands_arg = "" if args.bands == ap.get_default("bands") else f" --bands {args.bands}"
    for name in args.variants:
        load0 = os.getloadavg()[0]
        cfg = variant_config(name, args.seed, extra)
        label = f"{name}+{args.tag}" if args.tag else name
        run_dir = Path(args.run_root) / f"{label}_s{args.seed}"
        if args.evaluate:
            trainer, spent = Trainer.resume(run_dir), math.nan
            cfg = trainer.cfg
        else:
            trainer, spent = train_for(cfg, label, args.minutes, run_dir)
        lo, hi = VARIANTS[name][2]
        inside = [b for b in bands if b[0] >= lo - 1e-9 and b[1] <= hi + 1e-9] if lo < hi else [(lo, hi)]
        rows = [band_eval(trainer.policy, cfg, b) for b in inside]
        for r in rows:  # what standing still and obeying score on this task and band (scripted point movers)
            b = task_bounds(dataclasses.replace(character_config(cfg).task, speed_range=tuple(r["band"])), 4096)
            r.update(standing=b.standing, obeying=b.obeying, progress=b.progress(r["task_return"]))
        if not args.evaluate:
            (figs / f"tasks_{label}_s{args.seed}.json").write_text(json.dumps(rows, indent=1))
        clips = character_config(cfg).clips
        lines = [
            f"\n## Style with tasks: {label} ({datetime.date.today()}, issue 15)\n",
            f"Command: `benchmarks/humanoid_tasks.py --variants {name} --minutes {args.minutes:g} --seed {args.seed}"
            f"{bands_arg}{set_arg}`; "
            f"{trainer.steps:,} env steps in {spent / 60:.1f} min of training; load {load0:.2f} before, "
            f"{os.getloadavg()[0]:.2f} after ({lscpu_model()}). Paper's normalised return: {PAPER.get(name, '-')}.\n",
            "| target speed m/s | task return (0-1) | standing / obeying | from standing to obeying | fall rate | "
            "speed ratio | settled speed ratio from "
            + " / ".join(short(c) for c in clips) + f" starts (last {SETTLED_SECONDS:g} s) | "
            + " | ".join(f"distance to {short(c)} (floor)" for c in clips)
            + " |",
            "|---|---:|---:|---:|---:|---:|---:|" + "---:|" * len(clips),
        ]  # fmt: skip
        for r in rows:
            dist = " | ".join(f"{r[f'distance_{c}']:.2f} ({r[f'floor_{c}']:.2f})" for c in clips)
            settled = " / ".join(f"{r[f'settled_speed_ratio_from_{c}']:.2f}" for c in clips)
            lines.append(f"| {r['band'][0]:g}-{r['band'][1]:g} | {r['task_return']:.3f} | {r['standing']:.3f} / "
                         f"{r['obeying']:.3f} | {r['progress']:+.2f} | {r['fall_rate']:.2f} | "
                         f"{r['speed_ratio']:.2f} | {settled} | {dist} |")  # fmt: skip
        if args.evaluate:  # a re-reading of an existing run: printed, nothing appended
            print("\n".join(lines[2:]))
            continue
        lines += heading_media(trainer, name, args.seed, figs, run_dir, label)
        append_section(lines, args.out)


if __name__ == "__main__":
    main()
