"""Can the character's PD servos play a clip back at all? Open-loop tracking of the clip's own joint angles.

Before blaming the policy for a slow or short-stepping gait, check what the body does when its PD targets
are simply the clip's joint angles, step after step, from reference states (no policy, no learning). Each
environment starts at a clip phase (RSI, evenly spread over the clip) and, at each control step, gets as PD
targets the clip's joint angles ``--lead`` control steps ahead of the time it is at (0: the angles of the next
frame). Per clip and lead this reports, over ``--seconds``: the share of environments that fell (any body
other than the feet on the floor; early termination off), the ratio of the distance the root travelled on the
floor to the clip's over the same time (among those still up), and the mean absolute joint-angle error
against the clip at the same time, up to the first horizon.

A clip the servos follow at speed ratio near 1 for a second or more is physically within reach; one they
cannot follow even for half a second says the gains, the torque limits or the model stand between the policy
and the clip, whatever the reward. Usage::

    .venv/bin/python benchmarks/pd_playback.py --env quadruped-imitate --clips dog_pace,dog_trot,laikago_walk
    .venv/bin/python benchmarks/pd_playback.py ... --pd 300,5,100 600,10,100   # other servo settings too
    .venv/bin/python benchmarks/pd_playback.py ... --friction 0.5 2 --leads 0 --seconds 0.5   # other floors
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import sys
from pathlib import Path
from typing import Any

import torch

from ampkit.characters import CHARACTERS
from ampkit.characters.spec import JointPD
from ampkit.envs import get_env, make_env
from ampkit.envs.randomization import DomainRandomizationConfig, Range
from ampkit.motion.clip import load_clip
from ampkit.motion.commands import clip_stance

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line, lscpu_model  # noqa: E402


def playback(env: Any, times: torch.Tensor, steps: int, lead: int) -> dict[str, torch.Tensor]:
    """Track clip 0 open loop from ``times [E]`` for ``steps`` control steps, targets ``lead`` steps ahead.

    Returns per step ``k = 1..steps`` (rows) and environment (columns): ``fallen`` (bool, once fallen stays so),
    ``travel`` (root distance on the floor from the start, m), ``ref_travel`` (the clip's over the same time),
    and ``joint_error`` (mean absolute joint-coordinate error against the clip at the same time, rad).
    """
    e = times.shape[0]
    clips = torch.zeros(e, dtype=torch.long)
    env.reset_at(clips, times)
    lib, dt = env.lib, env.dt
    start = env.state.root_pos[:, :2].clone()
    ref_start = lib.sample(clips, times).root_pos[:, :2].double()
    down = torch.zeros(e, dtype=torch.bool)
    out: dict[str, list[torch.Tensor]] = {"fallen": [], "travel": [], "ref_travel": [], "joint_error": []}
    for k in range(1, steps + 1):
        target = lib.sample(clips, times + (k + lead) * dt).dof_pos.float()
        action = (target - env.action_offset) / env.cfg.action_scale
        _, _, _, extras = env.step(action)
        down |= extras["fallen"]
        now = lib.sample(clips, times + k * dt)
        out["fallen"].append(down.clone())
        out["travel"].append((env.state.root_pos[:, :2] - start).double().norm(dim=-1))
        out["ref_travel"].append((now.root_pos[:, :2].double() - ref_start).norm(dim=-1))
        out["joint_error"].append((env.state.dof_pos.double() - now.dof_pos.double()).abs().mean(-1))
    return {k: torch.stack(v) for k, v in out.items()}


def clip_stance_lines(clip: str, cycles: int = 4) -> str:
    """One table row: ``clip``'s stance drift (:func:`ampkit.motion.commands.clip_stance`), two thresholds."""
    c = load_clip(clip)
    a, b = clip_stance(c, 0.1, cycles), clip_stance(c, 0.25, cycles)
    if "foot_speed" not in a:
        return f"| {clip} | {a['root_speed']:.3f} | does not travel | | |"
    pair = {k: f"{a[k]:.2f} / {b[k]:.2f}" for k in ("planted_share", "implied_ratio")}
    return (f"| {clip} | {a['root_speed']:.3f} | {pair['planted_share']} | {a['foot_speed']:+.3f} / "
            f"{b['foot_speed']:+.3f} | {pair['implied_ratio']} |")  # fmt: skip


def summary(run: dict[str, torch.Tensor], k: int) -> dict[str, float]:
    """At step ``k`` (1-based): the share fallen, the travel ratio and joint error among those still up."""
    up = ~run["fallen"][k - 1]
    ratio = run["travel"][k - 1][up].sum() / run["ref_travel"][k - 1][up].sum() if bool(up.any()) else float("nan")
    err = run["joint_error"][:k, up].mean() if bool(up.any()) else float("nan")
    return {
        "fallen": float(run["fallen"][k - 1].double().mean()),
        "travel_ratio": float(ratio),
        "joint_error": float(err),
    }


def main() -> None:
    """Play each clip back at each lead and print or append the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="quadruped-imitate", help="a single-character imitation env")
    ap.add_argument("--clips", default="dog_pace,dog_trot,laikago_walk", help="clips to play back, one at a time")
    ap.add_argument("--envs", type=int, default=32, help="start phases per clip, evenly spread")
    ap.add_argument("--seconds", default="0.5,1,2", help="horizons to report")
    ap.add_argument("--leads", default="0,1,2", help="control steps the targets lead the clip by")
    ap.add_argument("--pd", nargs="*", default=[], metavar="KP,KD,LIMIT",
                    help="servo settings to try on every actuated joint, beside the character's own")  # fmt: skip
    ap.add_argument("--friction", nargs="*", type=float, default=[], metavar="MU",
                    help="ground friction coefficients to try with the character's own servos")  # fmt: skip
    ap.add_argument("--out", default=None, help="append the section to this markdown file")
    args = ap.parse_args()
    name = get_env(args.env).character
    own = CHARACTERS[name]
    horizons = [float(s) for s in args.seconds.split(",")]
    lines = [
        f"\n## Open-loop PD playback of clips on {args.env} ({datetime.date.today()})\n",
        f"Command: `{command_line()}`  ",
        f"Machine: {lscpu_model()}. {args.envs} start phases per clip, evenly spread; PD targets the clip's joint "
        "angles `lead` control steps ahead; early termination off. Travel ratio: root distance on the floor over "
        "the clip's in the same time, among environments still up; joint error: mean absolute joint-coordinate "
        "error against the clip up to the first horizon (rad).\n",
        f"Servos: `{name}`'s own, then each `--pd` setting (kp N m/rad, kd N m s/rad, torque limit N m) on every "
        "actuated joint (the run's character registry entry replaced, nothing written), then each `--friction` "
        "(the ground's sliding friction fixed by the env's domain randomisation) with the own servos.\n",
        "| servos | clip | lead | "
        + " | ".join(f"fallen by {h:g} s | travel ratio at {h:g} s" for h in horizons)
        + f" | joint error to {horizons[0]:g} s (rad) |",
        "|---|---|---:|" + "---:|---:|" * len(horizons) + "---:|",
    ]
    settings = [("own", own.pd_gains)] + [
        (pd, tuple(JointPD(j.joint, *(float(x) for x in pd.split(","))) for j in own.pd_gains)) for pd in args.pd
    ]
    for label, gains in settings:
        CHARACTERS[name] = dataclasses.replace(own, pd_gains=gains)
        lines += rows(args, label, horizons)
    CHARACTERS[name] = own
    for mu in args.friction:
        lines += rows(args, f"own, friction {mu:g}", horizons, DomainRandomizationConfig(friction=Range(mu, mu)))
    lines += [
        "\nThe clips' own stance feet (`ampkit.eval.stance.stance_drift` on the feet that are key bodies; planted "
        "below 0.1 / 0.25 of each foot's height range in two "
        "frames running): the root's speed along the clip's travel, the share of frames with a planted foot, the "
        "planted feet's mean forward speed there, and the travel ratio a body whose planted feet stay put would "
        "keep (1 - foot speed / root speed in those frames):\n",
        "| clip | root speed (m/s) | frames with a planted foot | planted feet forward (m/s) | implied travel ratio |",
        "|---|---:|---:|---:|---:|",
    ]
    for clip in args.clips.split(","):
        lines.append(clip_stance_lines(clip))
    append_section(lines, args.out)


def rows(
    args: argparse.Namespace, label: str, horizons: list[float], randomization: DomainRandomizationConfig | None = None
) -> list[str]:
    """The table rows of every clip and lead under the servo setting now registered (``label`` names it).

    ``randomization`` (a fixed ground friction) replaces the env's own, None keeps it.
    """
    lines = []
    extra = {} if randomization is None else {"randomization": randomization}
    for clip in args.clips.split(","):
        env: Any = make_env(args.env, args.envs, 0, threads=1, clips=(clip,), early_termination=(False,),
                            rsi_prob=1.0, **extra)  # fmt: skip
        steps = round(max(horizons) / env.dt)
        duration = float(env.lib.clip_duration[0])
        times = torch.arange(args.envs, dtype=torch.float64) * (duration / args.envs)
        for lead in (int(x) for x in args.leads.split(",")):
            run = playback(env, times, steps, lead)
            cells = []
            for h in horizons:
                s = summary(run, max(1, round(h / env.dt)))
                cells.append(f"{s['fallen']:.0%} | {s['travel_ratio']:.2f}")
            first = summary(run, max(1, round(horizons[0] / env.dt)))
            lines.append(f"| {label} | {clip} | {lead} | " + " | ".join(cells) + f" | {first['joint_error']:.3f} |")
    return lines


if __name__ == "__main__":
    main()
