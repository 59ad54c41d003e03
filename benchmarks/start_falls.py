"""How often a policy falls when every episode starts at one time of its clip (issue 16).

``fall_causes.py`` lists the clip times that falling episodes started at; this asks the converse: started
at exactly ``t`` (all environments, the goals drawn as the evaluation draws them), what share falls within
``--seconds``? A share near 1 at some times and near 0 a frame away marks a start the policy cannot handle,
whatever its goal. Each row also says whether ``t`` lies in the clip's frames that rise faster than free
fall allows (``ampkit motion info``'s support check).

    .venv/bin/python benchmarks/start_falls.py --run-dir runs/hms_as2_s1 --style jump --times 0.5 0.75 0.8
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path
from typing import Any

import torch

from ampkit.motion.commands import clip_support

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fall_causes import in_spans, open_run  # noqa: E402
from machine import append_section, command_line, lscpu_model, uptime  # noqa: E402


def first_falls(done: torch.Tensor, terminated: torch.Tensor) -> torch.Tensor:
    """``[N]`` bool: the environment's first episode ended by a termination.

    Args:
        done: ``[T, N]`` bool, an episode ended at step ``t``.
        terminated: ``[T, N]`` bool, it ended by a fall (or a failed simulation) rather than a time-out.
    """
    ended_before = torch.cumsum(done.long(), dim=0) - done.long() > 0  # an episode had already ended
    return (done & terminated & ~ended_before).any(dim=0)


@torch.no_grad()
def fall_share(policy: Any, env: Any, clip: int, t0: float, steps: int, deterministic: bool, seed: int) -> float:
    """Share of ``env``'s environments whose episode, started at ``t0`` s of clip ``clip``, falls within ``steps``.

    Every call draws from ``seed`` afresh (goals, resets, sampled actions), so a row does not depend on the
    rows before it. With mean actions the episodes start from one state and differ only in their goals.
    """
    env.reseed(seed)
    env.reset()  # goals and style as the evaluation draws them
    gen = torch.Generator().manual_seed(seed)
    n = env.num_envs
    obs = env.reset_at(torch.full((n,), clip), torch.full((n,), t0, dtype=torch.float64))
    dones, terms = [], []
    for _ in range(steps):
        obs, _, done, extras = env.step(policy.act(obs, deterministic=deterministic, generator=gen)[0])
        dones.append(done)
        terms.append(extras["terminated"])
    return float(first_falls(torch.stack(dones), torch.stack(terms)).float().mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-dir", required=True, help="a trained run")
    ap.add_argument("--style", default=None, help="commanded style of a multi-style run (its first clip is used)")
    ap.add_argument("--clip", default=None, help="the clip to start in (default: the style's first, or the run's)")
    ap.add_argument("--times", type=float, nargs="+", required=True, help="start times (s) in the clip")
    ap.add_argument("--seconds", type=float, default=3.0, help="how long each episode is watched")
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--stochastic", action="store_true", help="sample actions (default: the mean action)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", default=None, help="a results file to append the section to (default: print only)")
    args = ap.parse_args()
    before, policy, env = open_run(args.run_dir, args.envs, args.seed)
    if args.style is not None:
        if args.style not in getattr(env, "style_names", []):
            raise SystemExit(f"{args.run_dir}: no style {args.style!r}; it has {getattr(env, 'style_names', [])}")
        env.force_style(env.style_names.index(args.style))
    names = env.lib.clip_names
    own = list(env.mcfg.styles[env.style_names.index(args.style)].clips) if args.style is not None else names
    if not own and args.clip is None:
        raise SystemExit(f"style {args.style!r} has no clip (a data-free style); give --clip")
    name = args.clip or own[0]
    if name not in names:
        raise SystemExit(f"--clip {name}: not one of the run's clips {names}")
    clip = names.index(name)
    spans = clip_support(env.lib.clips[clip])["pushed_spans"]
    half = 0.5 / env.lib.clips[clip].fps
    steps = max(1, round(args.seconds / env.dt))
    rows = []
    for t0 in args.times:
        share = fall_share(policy, env, clip, t0, steps, not args.stochastic, args.seed)
        rows.append(f"| {t0:.3f} | {share:.2f} | {'yes' if in_spans(t0, spans, half) else 'no'} |")
        print(rows[-1], flush=True)
    lines = [
        f"## Falls from fixed start times (`{Path(args.run_dir).name}`, {name}, {datetime.date.today().isoformat()})",
        "",
        f"Command: `{command_line()}`  ",
        f"Machine: {lscpu_model()}; `uptime` before: {before}; after: {uptime()}  ",
        f"{args.envs} envs started at each time, {'sampled' if args.stochastic else 'mean'} actions, watched "
        f"{steps * env.dt:.1f} s; goals as the evaluation draws them, from seed {args.seed} afresh at each time"
        + (
            "."
            if args.stochastic
            else " (mean actions: the episodes start from one state and differ only in their "
            "goals, so a share is the share of the goals drawn that fall, not of independent trials)."
        ),
        "",
        "| start (s) | share falling | in the clip's pushed frames |",
        "|---:|---:|---|",
        *rows,
    ]
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
