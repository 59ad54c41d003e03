"""Motions built to fool the evaluation, judged against humanoid3d_walk: what each number says.

Every "policy" here is the walk clip altered kinematically (played slower, held on the spot,
frozen in its first frame, or replaced by the run clip), sampled like a 10 s evaluation episode
at 30 Hz. The pose error alone passes most of them; the other numbers must not.

    .venv/bin/python benchmarks/eval_fooling.py --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import subprocess
from collections.abc import Callable

import torch

from ampkit.eval.character_eval import FootGeometry, motion_flags, motion_report
from ampkit.eval.metrics import STD_FLOOR, classifier_auc, style_distance, style_distance_floor
from ampkit.features import amp_features
from ampkit.motion.clip import MotionClip, load_clip
from ampkit.motion.library import MotionLibrary
from ampkit.sim.batch_sim import BatchSim
from ampkit.state import BodyState

DT = 1.0 / 30.0
T = 301  # 10 s


def slowed(clip: MotionClip, speed: float) -> MotionClip:
    """The clip played at ``speed`` (frame durations stretched by 1/speed, velocities recomputed)."""
    return dataclasses.replace(clip, frame_dt=clip.frame_dt / speed, root_lin_vel=None, root_ang_vel=None, dof_vel=None)


def states(lib: MotionLibrary, times: torch.Tensor) -> BodyState:
    """Library states at ``times`` (clip 0)."""
    return lib.sample(torch.zeros(len(times), dtype=torch.long), times)


def on_the_spot(s: BodyState) -> BodyState:
    """Root held in place; every body keeps its offset from the root; no root travel velocity."""
    out = BodyState(**{k: v.clone() for k, v in s.as_dict().items()})
    d = s.root_pos[:, None, :2] - s.root_pos[:1, None, :2]
    out.body_pos[..., :2] -= d
    out.root_pos[:, :2] -= d[:, 0]
    out.root_lin_vel[:, :2] = 0.0
    return out


def windows(s: BodyState, prev: BodyState, spec: object) -> torch.Tensor:
    """``[T, 2F]`` feature windows ``[f(t), f(t - dt)]``."""
    return torch.cat((amp_features(s, spec), amp_features(prev, spec)), dim=-1)  # type: ignore[arg-type]


def main() -> None:
    """Judge each fooling motion and append the table to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/RESULTS.md")
    args = ap.parse_args()
    walk = load_clip("humanoid3d_walk")
    spec = walk.character
    feet = FootGeometry.from_model(BatchSim("humanoid", 1, 30, 600, 1).model, spec)
    t = torch.arange(T, dtype=torch.float64) * DT
    ref_lib = MotionLibrary([walk], dtype=torch.float64)
    ref = states(ref_lib, t)
    g = torch.Generator().manual_seed(0)
    # reference windows at random times: a pool for the statistics and the floor, a held-out set to compare with
    rt = torch.rand(3 * 8 * (T - 1), generator=g, dtype=torch.float64) * walk.duration
    pool_all = windows(states(ref_lib, rt), states(ref_lib, rt - DT), spec)
    n = 8 * (T - 1)  # as many windows as 8 evaluation episodes
    pool, held = pool_all[: 2 * n], pool_all[2 * n :]
    floor = style_distance_floor(pool, n, g, floor=STD_FLOOR, repeats=5)

    def motion(lib: MotionLibrary, edit: Callable[[BodyState], BodyState] = lambda s: s) -> tuple[BodyState, ...]:
        """(the 10 s motion, its windows at 8 x 300 random times) of ``lib``'s clip, through ``edit``."""
        tt = torch.rand(n, generator=g, dtype=torch.float64) * 10.0
        return edit(states(lib, t)), windows(edit(states(lib, tt)), edit(states(lib, tt - DT)), spec)

    run = load_clip("humanoid3d_run")
    cases = {
        "the clip itself": motion(ref_lib),
        "the clip at 0.75x": motion(MotionLibrary([slowed(walk, 0.75)], dtype=torch.float64)),
        "the clip at 0.5x": motion(MotionLibrary([slowed(walk, 0.5)], dtype=torch.float64)),
        "the clip at 0.1x": motion(MotionLibrary([slowed(walk, 0.1)], dtype=torch.float64)),
        "walk on the spot": motion(ref_lib, on_the_spot),
        "standing (frame 0 held)": motion(ref_lib, lambda s: s.index(torch.zeros(len(s.root_pos), dtype=torch.long))),
        "the run clip": motion(MotionLibrary([run], dtype=torch.float64)),
    }
    lines = [
        f"\n## Motions built to fool the evaluation ({datetime.date.today()})\n",
        "Command: `.venv/bin/python benchmarks/eval_fooling.py`. Each motion is the walk clip altered "
        "kinematically, 10 s at 30 Hz, judged against `humanoid3d_walk` played over the same times; style numbers "
        f"on {n} windows against {n} held-out reference windows (noise floor: two random halves of reference "
        f"windows, **{floor:.2f}**).\n",
        "| motion | DTW pose error (m) | speed ratio | cadence ratio | foot skate m/s (clip 0.196) | style distance "
        "| classifier AUC | flags |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for name, (s, w) in cases.items():
        r = motion_report(s, ref, spec, DT, feet)
        d = style_distance(w, held[:n], floor=STD_FLOOR, scale_from=pool)
        auc = classifier_auc(w, held, seed=0, floor=STD_FLOOR)
        flags = "; ".join(motion_flags(r)) or "-"
        lines.append(f"| {name} | {r['pose_error_dtw']:.3f} | {r['speed_ratio']:.2f} | {r['cadence_ratio']:.2f} | "
                     f"{r['foot_skate']:.3f} | {d:.1f} | {auc:.2f} | {flags} |")  # fmt: skip
        print(lines[-1])
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    lines.append(f"\n`uptime`: {load}\n")
    with open(args.out, "a") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
