"""Each foot's strikes per second under each clip: a trained run's policy beside the clip it imitates.

The evaluation's cadence ratio sums the strikes of all feet, and its per-foot ratios keep only the lowest and the
highest (``foot_cadence_ratio_min`` / ``_max``). This names the feet: per clip (in a multi-style run, a reset on a
clip commands its style), deterministic episodes from evenly spaced phases, early termination off, and per foot
the policy's strikes per second, the clip's over the same times, their ratio, and both swings (how high the foot
lifts, 2nd to 98th percentile). Strikes are counted as the evaluation counts them
(:func:`ampkit.eval.character_eval.strike_rates`). Usage::

    .venv/bin/python benchmarks/foot_strikes.py --run-dir runs/gaits --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit.eval import motion_metrics as M
from ampkit.eval.character_eval import GOALS, FootGeometry, strike_rates
from ampkit.eval.episodes import Episode, run_episodes, start_times
from ampkit.train.rollout import eval_env_for, load_run_policy, num_clips

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line, lscpu_model  # noqa: E402


def travel_turn(root_pos: np.ndarray, lag: int) -> float:
    """Degrees the direction of travel turns over a motion (counter-clockwise positive): ``root_pos [T, 3]``.

    The direction is that of the root's displacement over ``lag`` frames (a third of a second smooths out the
    sway within a stride); its angle is unwrapped, so two full circles read 720.
    """
    d = root_pos[lag:, :2] - root_pos[:-lag, :2]
    a = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    return float(np.degrees(a[-1] - a[0]))


def dominant_hz(x: np.ndarray, dt: float) -> np.ndarray:
    """``[J]`` the frequency (Hz) with the most power in each column of ``x [T, J]``, its mean taken out."""
    p = np.abs(np.fft.rfft(x - x.mean(axis=0), axis=0)) ** 2
    f = np.fft.rfftfreq(x.shape[0], dt)
    return np.asarray(f[1:][np.argmax(p[1:], axis=0)])


def foot_rows(episodes: list[Episode], feet: tuple[int, ...], dt: float) -> dict[str, np.ndarray]:
    """Means over ``episodes`` (one clip's) of each foot's strikes/s and swing (m), the policy's and the clip's.

    Returns ``policy``, ``clip``, ``policy_swing`` and ``clip_swing``, each ``[F]`` for the bodies ``feet``, and
    ``turn`` (degrees): the mean over episodes of how far the policy's travel direction turned (:func:`travel_turn`);
    ``policy_hz`` and ``clip_hz``: the median over joints of each joint angle's main frequency (:func:`dominant_hz`).
    """
    keys = ("policy", "clip", "policy_swing", "clip_swing", "turn", "policy_hz", "clip_hz")
    out: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    for ep in episodes:
        for tag, st in (("policy_hz", ep.policy), ("clip_hz", ep.reference)):
            out[tag].append(np.asarray(np.median(dominant_hz(st.dof_pos.double().numpy(), dt))))
        out["turn"].append(np.asarray(abs(travel_turn(ep.policy.root_pos.double().numpy(), round(ep.fps / 3)))))
        for tag, st in (("policy", ep.policy), ("clip", ep.reference)):
            z = st.body_pos.double().numpy()[:, list(feet), 2]
            out[tag].append(strike_rates(z, dt))
            lo, hi = M.foot_swing(z)
            out[tag + "_swing"].append(hi - lo)
    return {k: np.mean(v, axis=0) for k, v in out.items()}


def table(rows: dict[str, dict[str, np.ndarray]], names: list[str]) -> list[str]:
    """Markdown rows: clip, foot, strikes/s (policy, clip, ratio) and swing in cm (policy / clip)."""
    lines = ["| clip | foot | policy strikes/s | clip's | ratio | swing, policy / clip (cm) |",
             "|---|---|---:|---:|---:|---:|"]  # fmt: skip
    for clip, r in rows.items():
        for f, name in enumerate(names):
            ratio = r["policy"][f] / r["clip"][f] if r["clip"][f] > 0 else float("nan")
            lines.append(f"| {clip} | {name} | {r['policy'][f]:.2f} | {r['clip'][f]:.2f} | {ratio:.2f} | "
                         f"{100 * r['policy_swing'][f]:.1f} / {100 * r['clip_swing'][f]:.1f} |")  # fmt: skip
    turns = ", ".join(f"{clip} {float(r['turn']):.0f}" for clip, r in rows.items())
    lines.append(
        f"\nHow far the policy's direction of travel turned in an episode (degrees, mean of |net turn|): {turns}."
    )
    hz = ", ".join(f"{clip} {float(r['policy_hz']):.2f} / {float(r['clip_hz']):.2f}" for clip, r in rows.items())
    lines.append(f"Dominant frequency of the joint angles (Hz, median over joints; policy / clip): {hz}.")
    return lines


def measure(
    run_dir: Path, seconds: float, phases: int, seed: int, goal: str = "task"
) -> tuple[dict[str, Any], list[str], int]:
    """``({clip: foot_rows}, foot names, trained steps)`` of the run in ``run_dir`` (``goal``: see ``ampkit eval``)."""
    cfg, policy, state = load_run_policy(run_dir)
    env: Any = eval_env_for(cfg, num_clips(cfg) * phases, seconds, seed, goal)
    clips, times = start_times(env.lib.clip_duration, phases, 0, torch.Generator().manual_seed(seed))
    episodes = run_episodes(policy, env, clips, times, max(1, round(seconds / env.dt)), goal)
    feet = FootGeometry.from_model(env.sim.model, env.spec)
    skel = env.spec.skeleton()
    rows = {}
    for c, name in enumerate(env.lib.clip_names):
        rows[name] = foot_rows([ep for ep in episodes if ep.clip_id == c], feet.bodies, env.dt)
    return rows, [skel.body_names[b] for b in feet.bodies], int(state.get("steps", 0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run-dir", type=Path, required=True, help="a directory written by `ampkit train` or a benchmark")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of each episode (s)")
    ap.add_argument("--phases", type=int, default=4, help="evenly spaced clip phases per clip")
    ap.add_argument("--seed", type=int, default=0, help="seed of the evaluation environments")
    ap.add_argument("--goal", choices=GOALS, default="task",
                    help="heading tasks: goals as in training (they change; the character turns), or one goal per "
                         "episode, the clip's own mean velocity")  # fmt: skip
    ap.add_argument("--out", type=Path, help="append the section to this markdown file (default: print only)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows, names, steps = measure(args.run_dir, args.seconds, args.phases, args.seed, args.goal)
    lines = [
        f"\n## Each foot's strikes under each clip: `{args.run_dir}`, goals `{args.goal}` ({datetime.date.today()})\n",
        f"Command: `{command_line()}`  ",
        f"Machine: {lscpu_model()}. The run's policy at {steps:,} env steps; {args.phases} deterministic "
        f"{args.seconds:g} s episodes per clip from evenly spaced phases, early termination off, goals `{args.goal}` "
        "(`ampkit eval --goal`). Strikes as the "
        "evaluation counts them (each foot on its own swing; under 2 cm it does not step).\n",
        *table(rows, names),
    ]
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
