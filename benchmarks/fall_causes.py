"""Where a heading-task policy falls: right after its goal turns, or anywhere (issue 16).

The multi-style benchmarks count falls per minute of RSI episodes under each command, with goals drawn
and changed as in training (a new heading at random times, on average every ``task.change_seconds``).
This runs the same episodes (the benchmark's evaluation environment: early termination on, RSI starts,
deterministic actions) under each commanded style and splits the watched time and the falls in two: the
``--window`` seconds after a goal change, and the rest. The two fall rates say whether the falls come
from turning (a rate near changes far above the rate elsewhere) or from the motion itself (alike). Per
fall it also keeps the turn of the last change (degrees) and the episode's start time in its clip.

    .venv/bin/python benchmarks/fall_causes.py --run-dir runs/hms_rel8 --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit.motion.commands import clip_support
from ampkit.train.builders import make_eval_env
from ampkit.train.config import TrainConfig, parse_set, with_overrides
from ampkit.train.rollout import load_run_policy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line, lscpu_model, uptime  # noqa: E402


def split_rates(since: np.ndarray, fell: np.ndarray, window: int, dt: float) -> dict[str, float]:
    """Falls per minute within ``window`` steps after a goal change and elsewhere.

    Args:
        since: ``[T, N]`` steps since the environment's last goal change when step ``t`` ended (0: it
            changed at that step; ``inf``: none yet in this episode). Each entry is one watched step.
        fell: ``[T, N]`` bool, the episode ended by a fall at that step.
        window: steps after a change that count as "near" (``since < window``).
        dt: seconds per step.

    Returns:
        ``falls_near``, ``falls_away``, ``minutes_near``, ``minutes_away``, ``rate_near`` and ``rate_away``
        (falls per minute; nan where no time was watched), ``share_falls_near`` (nan without falls) and
        ``share_time_near``.
    """
    near = since < window
    out = {
        "falls_near": float((fell & near).sum()),
        "falls_away": float((fell & ~near).sum()),
        "minutes_near": float(near.sum()) * dt / 60.0,
        "minutes_away": float((~near).sum()) * dt / 60.0,
    }
    for k in ("near", "away"):
        out[f"rate_{k}"] = out[f"falls_{k}"] / out[f"minutes_{k}"] if out[f"minutes_{k}"] else math.nan
    falls = out["falls_near"] + out["falls_away"]
    out["share_falls_near"] = out["falls_near"] / falls if falls else math.nan
    out["share_time_near"] = out["minutes_near"] / (out["minutes_near"] + out["minutes_away"])
    return out


def rates_by_age(age: np.ndarray, fell: np.ndarray, edges: list[float], dt: float) -> list[float]:
    """Falls per minute of watched time in each bin ``(edges[i], edges[i + 1]]`` of seconds into the episode.

    ``age [T, N]``: steps since the episode began when step ``t`` ended (1 at its first step), so a step counts
    in the bin its end time lies in, closed above (a fall in the step that ends at exactly 2 s is one of
    ``(1, 2]``); ``fell [T, N]`` as in :func:`split_rates`. nan for a bin with no watched time.
    """
    sec = age * dt
    out = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        inside = (sec > lo) & (sec <= hi)
        minutes = float(inside.sum()) * dt / 60.0
        out.append(float((fell & inside).sum()) / minutes if minutes else math.nan)
    return out


def rates_by_state(
    value: np.ndarray, fell: np.ndarray, age: np.ndarray, lag: int, edges: list[float], dt: float
) -> tuple[list[float], list[float], int]:
    """Falls per minute by the state ``lag`` steps before: what the character was doing when it began to fall.

    Args:
        value: ``[T, N]`` a per-step quantity (e.g. the heading error, degrees) when step ``t`` ended.
        fell: ``[T, N]`` bool, the episode ended by a fall at that step.
        age: ``[T, N]`` steps since the episode began (as in :func:`rates_by_age`).
        lag: a fall at step ``t`` counts against ``value[t - lag]`` of the same episode; a step is watched time
            only if the step ``lag`` later is in its episode (not the last ``lag`` steps of the rollout, whose
            sequel is unseen, nor of an episode, whose sequel is another episode's).
        edges: bins ``[edges[i], edges[i + 1])`` of ``value``.
        dt: seconds per step.

    Returns:
        ``(falls per minute per bin (nan: never watched), share of the watched time per bin, falls left out
        because they came within lag steps of their episode's start)``.
    """
    steps = value.shape[0]
    watched = value[: steps - lag]
    same = age[lag:] == age[: steps - lag] + lag  # [T - lag, N] step t + lag is in step t's episode
    t, i = np.nonzero(fell)
    keep = age[t, i] > lag
    at = value[t[keep] - lag, i[keep]]
    rates, shares = [], []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        inside = (watched >= lo) & (watched < hi) & same
        minutes = float(inside.sum()) * dt / 60.0
        rates.append(float(((at >= lo) & (at < hi)).sum()) / minutes if minutes else math.nan)
        shares.append(float(inside.sum()) / max(1, int(same.sum())))
    return rates, shares, int((~keep).sum())


def turn_degrees(before: torch.Tensor, after: torch.Tensor) -> torch.Tensor:
    """Signed angle (degrees, counter-clockwise positive) from unit directions ``before`` to ``after``: ``[N, 2]``."""
    cross = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
    return torch.rad2deg(torch.atan2(cross, (before * after).sum(-1)))


@torch.no_grad()
def watch(policy: Any, env: Any, steps: int, deterministic: bool = True) -> dict[str, Any]:
    """``steps`` control steps of ``env`` (resets as in training), the mean action or (``deterministic=False``) sampled.

    Returns ``[T, N]`` arrays ``since`` (steps since the last goal change), ``fell``, ``age`` and
    ``heading_error`` (degrees between the facing and the goal's direction), and a record per fall (its
    episode's start time and clip index, the time since the last goal change and that change's turn).
    """
    n = env.num_envs
    obs = env.reset()
    since = torch.full((n,), math.inf)
    turn = torch.zeros(n)
    starts = env.start_time.clone()
    clips = env.clip_ids.clone()
    direction = env.task.target_dir.clone()
    all_since, all_fell, all_age, all_err, falls = [], [], [], [], []
    age = torch.zeros(n)
    for _ in range(steps):
        obs, _, done, extras = env.step(policy.act(obs, deterministic=deterministic)[0])
        # a finished episode's reset draws its successor's first goal: not a change within the episode that ended
        changed = ((env.task.target_dir - direction).norm(dim=-1) > 1e-6) & ~done
        turn = torch.where(changed, turn_degrees(direction, env.task.target_dir), turn)
        since = torch.where(changed, torch.zeros(n), since + 1)
        fell = done & extras["terminated"]
        age += 1
        all_since.append(since.clone())
        all_age.append(age.clone())
        goal = torch.atan2(env.task.target_dir[:, 1], env.task.target_dir[:, 0])
        err = torch.remainder(goal - env.heading(env.state) + math.pi, 2 * math.pi) - math.pi
        all_err.append(torch.rad2deg(err.abs()))
        all_fell.append(fell.clone())
        for i in torch.nonzero(fell).flatten().tolist():
            s = float(since[i])
            falls.append({"start_s": float(starts[i]), "clip": int(clips[i]), "since_change_s": s * env.dt,
                          "turn_deg": float(turn[i]) if math.isfinite(s) else math.nan})  # fmt: skip
        since[done], turn[done], age[done] = math.inf, 0.0, 0.0
        starts[done] = env.start_time[done].to(starts.dtype)
        clips[done] = env.clip_ids[done]
        direction = env.task.target_dir.clone()
    return {"since": torch.stack(all_since).numpy(), "fell": torch.stack(all_fell).numpy(),
            "age": torch.stack(all_age).numpy(), "heading_error": torch.stack(all_err).numpy(),
            "falls": falls}  # fmt: skip


#: Bins of the heading error (degrees): on course, turning, facing away.
ERROR_EDGES = [0.0, 30.0, 90.0, 180.01]


def in_spans(t: float, spans: list[list[float]], half_frame: float) -> bool:
    """Whether time ``t`` (s) lies within ``half_frame`` of one of the ``[first, last]`` frame ``spans``."""
    return any(a - half_frame <= t <= b + half_frame for a, b in spans)


def open_run(run_dir: str, envs: int, seed: int, sets: Sequence[str] = ()) -> tuple[str, Any, Any]:
    """One torch thread, the machine's ``uptime`` line now, the run's last policy and its evaluation environment.

    ``sets``: ``FIELD=VALUE`` overrides of the run's saved config for the evaluation only, e.g.
    ``env_config.styles.jump.goal_angle=none`` to ask a policy trained on narrow turns for any turn.
    """
    torch.set_num_threads(1)
    before = uptime()
    cfg, policy, _ = load_run_policy(run_dir)
    if sets:
        cfg = with_overrides(cfg, parse_set(TrainConfig, sets))
    return before, policy, make_eval_env(cfg, envs, seed)


def fmt(x: float, spec: str = ".2f") -> str:
    """``x`` formatted, or ``-`` for nan."""
    return "-" if math.isnan(x) else format(x, spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-dir", required=True, help="a trained heading-task run (multi-style or not)")
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=600, help="control steps watched per commanded style")
    ap.add_argument("--window", type=float, default=1.5, help="seconds after a goal change that count as near it")
    ap.add_argument(
        "--lag", type=float, default=0.5, help="seconds before a fall whose heading error it counts against"
    )
    ap.add_argument("--styles", nargs="+", default=None, help="commanded styles to watch (default: every one)")
    ap.add_argument("--seed", type=int, default=4242)
    ap.add_argument("--out", default=None, help="a results file to append the section to (default: print only)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override a field of the run's config for this evaluation only (repeatable), e.g. "
                         "env_config.styles.jump.goal_angle=none for goals over the whole circle")  # fmt: skip
    ap.add_argument("--sampled", action="store_true", help="sample the policy's actions as in training (default: mean)")
    args = ap.parse_args()
    torch.manual_seed(args.seed)  # the sampled actions' draws
    before, policy, env = open_run(args.run_dir, args.envs, args.seed, args.set)
    if getattr(env.task.cfg, "name", None) != "heading":
        raise SystemExit(f"{args.run_dir}: task {env.task.cfg.name!r} has no headings that change; use a heading run")
    names = list(getattr(env, "style_names", ["(one style)"]))
    window = max(1, round(args.window / env.dt))
    lag = max(1, round(args.lag / env.dt))
    episode_s = env.max_episode_length * env.dt
    edges = [float(x) for x in np.arange(0.0, episode_s + 1e-9, 2.0)]
    edges[-1] = max(edges[-1], episode_s)
    rows, notes = [], []
    support = [clip_support(c) for c in env.lib.clips]  # the frames free fall cannot explain, per clip
    for s, name in enumerate(names):
        if args.styles is not None and name not in args.styles:
            continue
        if hasattr(env, "force_style"):
            env.force_style(s)
        w = watch(policy, env, args.steps, deterministic=not args.sampled)
        r = split_rates(w["since"], w["fell"], window, env.dt)
        near = [f for f in w["falls"] if f["since_change_s"] < window * env.dt]
        turns = [abs(f["turn_deg"]) for f in near]
        by_age = " / ".join(fmt(x) for x in rates_by_age(w["age"], w["fell"], edges, env.dt))
        rates, shares, early = rates_by_state(w["heading_error"], w["fell"], w["age"], lag, ERROR_EDGES, env.dt)
        by_error = " / ".join(f"{fmt(r)} ({sh:.0%})" for r, sh in zip(rates, shares, strict=True))
        median_turn = fmt(float(np.median(turns)) if turns else math.nan, ".0f")
        rows.append(f"| {name} | {int(r['falls_near'] + r['falls_away'])} | "
                    f"{r['minutes_near'] + r['minutes_away']:.1f} | {fmt(r['share_falls_near'], '.0%')} | "
                    f"{r['share_time_near']:.0%} | {fmt(r['rate_near'])} | {fmt(r['rate_away'])} | "
                    f"{median_turn} | {by_age} | {by_error} |")  # fmt: skip
        if w["falls"]:
            starts = ", ".join(f"{f['start_s']:.2f}" for f in sorted(w["falls"], key=lambda f: f["start_s"]))
            pushed = sum(
                in_spans(f["start_s"], support[f["clip"]]["pushed_spans"], 0.5 / env.lib.clips[f["clip"]].fps)
                for f in w["falls"]
            )
            spans = sorted({f"{a:.2f}-{b:.2f}" for c in {f["clip"] for f in w["falls"]}
                            for a, b in support[c]["pushed_spans"]})  # fmt: skip
            where = ", ".join(spans) + " s" if spans else "the clip has none"
            notes.append(
                f"- {name}: falls from episodes started at {starts} s of the clip ({early} within "
                f"{lag * env.dt:.1f} s of their start, left out of the heading-error split); {pushed} of "
                f"{len(w['falls'])} started in frames that rise faster than free fall allows with no body "
                f"within 2 cm of the floor ({where}; `ampkit motion info`)"
            )
    changed = f", except for this evaluation's overrides {', '.join(f'`{x}`' for x in args.set)}" if args.set else ""
    lines = [
        f"## Where the policy falls: after its heading goal turns, or anywhere (`{Path(args.run_dir).name}`, "
        f"{datetime.date.today().isoformat()})",
        "",
        f"Command: `{command_line()}`  ",
        f"Machine: {lscpu_model()}; `uptime` before: {before}; after: {uptime()}  ",
        f"{args.envs} envs x {args.steps} control steps per commanded style "
        f"({args.envs * args.steps * env.dt / 60:.1f} env-minutes), "
        f"{'sampled actions (as in training)' if args.sampled else 'deterministic actions'}, early termination "
        f"and RSI probability as in training, starts uniform over each clip (adaptive starts off), goals drawn and "
        f"changed as in training (on average every "
        f"{env.task.cfg.change_seconds:g} s){changed}. Near: within {window * env.dt:.2f} s after a goal change.",
        "",
        "| commanded | falls | env-minutes | falls near a change | time near a change | falls per minute near "
        "| elsewhere | median turn of those changes (deg) | falls per minute by seconds into the episode ("
        + ", ".join(f"{a:g}-{b:g}" for a, b in zip(edges[:-1], edges[1:], strict=True))
        + f") | falls per minute by the heading error {lag * env.dt:.1f} s before ("
        + ", ".join(f"{a:g}-{b:.0f} deg" for a, b in zip(ERROR_EDGES[:-1], ERROR_EDGES[1:], strict=True))
        + "; share of the time) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        *rows,
        "",
        *notes,
    ]
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
