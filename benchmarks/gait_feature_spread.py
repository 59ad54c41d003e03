"""How a multi-style env's reference spreads weigh in its style distance, with and without the 0.05 floor.

The style distance standardises each feature by the reference's spread. A feature the reference barely varies
then turns a small deviation into many standard deviations: 1 cm on a spread of 0.5 mm counts 400. This
measures, on the reference clips alone (no policy, no training), per style and feature group: how many
features the distance keeps, how many have a spread below :data:`ampkit.eval.metrics.STD_FLOOR`, the smallest
spread and which feature has it; then each style's reference windows against every other style's reference,
unfloored and floored, per group, beside the noise floor (two random halves of one style's windows). Usage::

    .venv/bin/python benchmarks/gait_feature_spread.py --env quadruped-gaits --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path
from typing import Any

import torch

from ampkit.envs import make_env
from ampkit.eval.metrics import STD_FLOOR, standardizer, style_distance, style_distance_by_group, style_distance_floor
from ampkit.features import amp_feature_dim, amp_feature_groups

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, command_line  # noqa: E402

ROOT = ("height", "rot6d[0]", "rot6d[1]", "rot6d[2]", "rot6d[3]", "rot6d[4]", "rot6d[5]",
        "lin_vel.x", "lin_vel.y", "lin_vel.z", "ang_vel.x", "ang_vel.y", "ang_vel.z")  # fmt: skip
"""The 13 root features of a frame, in :func:`ampkit.features.amp_features`' order (heading frame)."""


def feature_name(i: int, f: int, groups: dict[str, torch.Tensor]) -> str:
    """Name of window feature ``i`` (``f`` features a frame): a root feature by name, others as ``group[k]``."""
    frame, j = divmod(i, f)
    if j < len(ROOT):
        return f"{ROOT[j]} (frame t-{frame})"
    g, idx = next((g, idx) for g, idx in groups.items() if bool((idx == j).any()))
    return f"{g}[{int((idx == j).nonzero()[0])}] (frame t-{frame})"


def spread_rows(ref: torch.Tensor, groups: dict[str, torch.Tensor], f: int, floor: float) -> list[dict[str, Any]]:
    """Per group of ``[B, D]`` reference windows: features kept, how many spread below ``floor``, the smallest one.

    Returns ``[{"group", "kept", "below", "min_std", "min_name"}]`` (kept: spread at least 1e-4).
    """
    keep, _, std = standardizer(ref)
    rows = []
    for g, idx in groups.items():
        kept = idx[keep[idx]]
        low = int((std[kept] < floor).sum())
        j = int(kept[std[kept].argmin()]) if len(kept) else -1
        rows.append({"group": g, "kept": len(kept), "below": low, "min_std": float(std[j]) if j >= 0 else float("nan"),
                     "min_name": feature_name(j, f, groups) if j >= 0 else "-"})  # fmt: skip
    return rows


def main() -> None:
    """Measure, print and append the section."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="quadruped-gaits", help="a multi-style character env")
    ap.add_argument("--windows", type=int, default=4000, help="reference windows per style")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="append the section to this markdown file")
    args = ap.parse_args()
    torch.manual_seed(args.seed)
    env: Any = make_env(args.env, 2, args.seed, threads=1)
    refs = env.sample_reference_amp_obs_styles(args.windows)
    names, f = list(env.style_names), amp_feature_dim(env.spec)
    groups = amp_feature_groups(env.spec, env.cfg.history)
    n = args.windows // 2
    lines = [
        f"\n## How the reference spreads weigh in {args.env}'s style distance (reference clips only, "
        f"{datetime.date.today()})\n",
        f"Command: `{command_line()}`  ",
        f"{args.windows} reference windows per style ({env.cfg.history} frames, {f} features a frame); the floor "
        f"is `STD_FLOOR` = {STD_FLOOR} (rad, m, m/s, rad/s). No policy: these are the clips' own numbers.\n",
        "| style | group | features kept | spread below the floor | smallest spread | its feature |",
        "|---|---|---:|---:|---:|---|",
    ]
    for s, ref in refs.items():
        for r in spread_rows(ref, groups, f, STD_FLOOR):
            lines.append(f"| {names[s]} | {r['group']} | {r['kept']} | {r['below']} | {r['min_std']:.2g} | "
                         f"{r['min_name']} |")  # fmt: skip
    keys = list(groups)
    lines += [
        "\nStyle i's reference windows (the first half) against style j's reference (all of it), not floored / "
        "floored, in all and per group; the last rows are two random halves of one style (the noise floor):\n",
        "| windows of | against | all | " + " | ".join(keys) + " |",
        "|---|---|---:|" + "---:|" * len(keys),
    ]

    def cell(a: float, b: float) -> str:
        return f"{a:.3g} / {b:.3g}"

    for i, wi in refs.items():
        for j, rj in refs.items():
            if i == j:
                continue
            raw, low = (
                style_distance_by_group(wi[:n], rj, groups),
                style_distance_by_group(wi[:n], rj, groups, STD_FLOOR),
            )
            every = cell(style_distance(wi[:n], rj), style_distance(wi[:n], rj, floor=STD_FLOOR))
            per = " | ".join(cell(raw[k], low[k]) for k in keys)
            lines.append(f"| {names[i]} | {names[j]} | {every} | {per} |")
    for s, ref in refs.items():
        raw = style_distance_floor(ref, n, torch.Generator().manual_seed(args.seed), repeats=5)
        low = style_distance_floor(ref, n, torch.Generator().manual_seed(args.seed), floor=STD_FLOOR, repeats=5)
        lines.append(f"| {names[s]} (half) | {names[s]} (other half) | {cell(raw, low)} |" + " |" * len(keys))
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
