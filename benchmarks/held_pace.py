"""How fast a commanded style goes along held goals, with the policy's mean action and with sampled actions (issue 16).

Every evaluation judges the deterministic policy (its mean action); training runs the sampled one. Where a
style goes slower in the clip episodes than its training log says (the jump: 0.79 of its clip's speed, 1.16 of
its targets in training), the two may differ. This runs ``ampkit.eval.held_goal.held_goal_speeds`` for one
style at several target speeds, once with each, from the same starts and the same seed:

    .venv/bin/python benchmarks/held_pace.py --run-dir runs/hms_ga_s0 --style jump --speeds 0.3,0.45,0.6,0.8,1.0
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path
from typing import Any

import torch

from ampkit.eval.episodes import clip_velocity
from ampkit.eval.held_goal import held_goal_speeds
from ampkit.train.rollout import eval_env_for, load_run_policy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line, lscpu_model, uptime  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-dir", required=True, help="a trained multi-style heading run")
    ap.add_argument("--style", required=True, help="the commanded style, by name")
    ap.add_argument("--speeds", default="0.3,0.45,0.6,0.8,1.0", help="held target speeds (m/s), comma-separated")
    ap.add_argument("--envs-per-speed", type=int, default=8, help="episodes per target speed (phases spread)")
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--settle", type=float, default=2.0, help="seconds left out at the start")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="a results file to append the section to (default: print only)")
    args = ap.parse_args()
    speeds = [float(x) for x in args.speeds.split(",")]
    torch.set_num_threads(1)
    before = uptime()
    cfg, policy, _ = load_run_policy(args.run_dir)
    env: Any = eval_env_for(cfg, args.envs_per_speed * len(speeds), args.seconds, args.seed, goal="clip")
    names = list(env.style_names)
    if args.style not in names:
        raise SystemExit(f"--style {args.style!r}: the run's styles are {names}")
    s = names.index(args.style)
    own = torch.nonzero(env.style_weights[s] > 0).squeeze(-1)
    _, clip_speed = clip_velocity(env.lib, own, torch.zeros(len(own), dtype=torch.float64))
    rows = []
    for det in (True, False):
        torch.manual_seed(args.seed)  # the sampled actions' draws, the same for every call
        r = held_goal_speeds(policy, env, s, speeds, args.seconds, args.settle, deterministic=det)
        per = " | ".join(f"{x:.2f} ({x * v:.2f} m/s)" for x, v in zip(r["held_speed_ratio_by_speed"], r["held_speeds"],
                                                                        strict=True))  # fmt: skip
        rows.append(f"| {'mean action' if det else 'sampled'} | {per} | {r['held_direction_error_deg']:.0f} | "
                    f"{r['held_fall_rate']:.2f} |")  # fmt: skip
    lines = [
        f"## Held goals with the mean action and with sampled actions (`{Path(args.run_dir).name}`, "
        f"{args.style}, {datetime.date.today().isoformat()})",
        "",
        f"Command: `{command_line()}`  ",
        f"Machine: {lscpu_model()}; `uptime` before: {before}; after: {uptime()}  ",
        f"{args.envs_per_speed} episodes of {args.seconds:g} s per target speed, starts spread over the phases of "
        f"the style's clips, the command forced, one goal straight ahead held; speed along it over the target from "
        f"{args.settle:g} s on (in brackets: m/s); the same starts for both rows."
        + f" The style's clips' own speeds: {', '.join(f'{float(v):.3f}' for v in clip_speed)} m/s.",
        "",
        "| actions | " + " | ".join(f"{v:g} m/s" for v in speeds) + " | direction error (deg) | falls |",
        "|---|" + "---:|" * (len(speeds) + 2),
        *rows,
    ]
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
