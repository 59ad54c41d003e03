"""Which features tell a multi-style run's motion from its clips: what its discriminators can win on.

A discriminator that tells the policy from the clips almost without error (the gaits' run near 0.999 on the
policy's windows) leaves a small, flat style reward. This finds the features that make that easy. For each
style with clips: the policy's windows from deterministic clip episodes (goals ``clip``, the command held,
as ``ampkit eval`` runs them) against reference windows of the style's clips, feature by feature:

- ``AUC``: the chance that a random policy window has the larger value (Mann-Whitney U over both sample
  sizes; 0.5: no single threshold on it tells them apart, 0 or 1: it alone does);
- ``shift``: the difference of the means in units of the reference's spread (floored at
  :data:`ampkit.eval.metrics.STD_FLOOR`, as the style distance floors it);
- ``spread ratio``: the policy's spread over the reference's.

Features the reference never varies (spread below 1e-4, masked out of the discriminator's input too) are left
out. The table lists the ``--top`` features by ``|AUC - 0.5|`` per style and, beside, a small classifier's
held-out AUC on all features together. Usage::

    .venv/bin/python benchmarks/feature_gaps.py --run-dir runs/gaits --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit.eval.episodes import run_episodes
from ampkit.eval.metrics import STD_FLOOR, classifier_auc
from ampkit.features import amp_feature_dim, amp_feature_groups
from ampkit.train.rollout import eval_env_for, load_run_policy, num_clips

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gait_feature_spread import feature_name  # noqa: E402
from machine import append_section, command_line, lscpu_model  # noqa: E402


def feature_auc(policy: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``[D]``: per feature, the share of (policy, reference) pairs where the policy's value is larger (ties 1/2).

    Args:
        policy: ``[n1, D]`` windows.
        reference: ``[n2, D]`` windows.
    """
    from scipy.stats import mannwhitneyu

    u = mannwhitneyu(policy, reference, axis=0).statistic  # U of the first sample: pairs it wins, ties 1/2
    return np.asarray(u, dtype=float) / (len(policy) * len(reference))


def feature_gaps(policy: np.ndarray, reference: np.ndarray, min_std: float = 1e-4) -> dict[str, np.ndarray]:
    """Per feature the reference varies: ``index``, ``auc``, ``shift`` and ``spread_ratio`` (see the module text).

    Args:
        policy: ``[n1, D]`` windows.
        reference: ``[n2, D]`` windows.
        min_std: features whose reference spread is below this are left out.
    """
    r_std = reference.std(axis=0)
    keep = np.flatnonzero(r_std >= min_std)
    p, r = policy[:, keep], reference[:, keep]
    floor = np.maximum(r_std[keep], STD_FLOOR)
    return {
        "index": keep,
        "auc": feature_auc(p, r),
        "shift": (p.mean(axis=0) - r.mean(axis=0)) / floor,
        "spread_ratio": p.std(axis=0) / r_std[keep],
    }


def style_windows(run_dir: Path, phases: int, seconds: float, seed: int) -> tuple[Any, dict[str, np.ndarray]]:
    """``(env, {style: [n, D] policy windows})`` from ``phases`` clip episodes per clip, goals ``clip``."""
    cfg, policy, _ = load_run_policy(run_dir)
    torch.set_num_threads(1)
    n_clips = num_clips(cfg)
    env: Any = eval_env_for(cfg, n_clips * phases, seconds, seed, "clip")
    clips = torch.arange(n_clips).repeat_interleave(phases)
    frac = torch.arange(phases, dtype=torch.float64).repeat(n_clips) / phases
    times = frac * env.lib.clip_duration[clips].to(torch.float64)
    eps = run_episodes(policy, env, clips, times, round(seconds / env.dt), "clip")
    out: dict[str, list[np.ndarray]] = {}
    for ep in eps:
        name = env.style_names[int(env.clip_style[ep.clip_id])]
        # the first history - 1 windows hold frames of the reset (the reference's own)
        out.setdefault(name, []).append(ep.amp_obs[env.cfg.history - 1 :].numpy())
    return env, {k: np.concatenate(v) for k, v in out.items()}


def main() -> None:
    """Measure, print and optionally append the section."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-dir", required=True, help="a multi-style run (ampkit train or a benchmark)")
    ap.add_argument("--phases", type=int, default=4, help="evenly spaced clip phases per clip")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of each clip episode (s)")
    ap.add_argument("--windows", type=int, default=4000, help="reference windows per style")
    ap.add_argument("--top", type=int, default=8, help="features listed per style")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="append the section to this markdown file")
    args = ap.parse_args()
    env, windows = style_windows(Path(args.run_dir), args.phases, args.seconds, args.seed)
    torch.manual_seed(args.seed)
    refs = env.sample_reference_amp_obs_styles(args.windows)
    f = amp_feature_dim(env.spec)
    groups = amp_feature_groups(env.spec, env.cfg.history)
    lines = [
        f"\n## Which features tell `{args.run_dir}`'s motion from its clips ({datetime.date.today()})\n",
        f"Command: `{command_line()}`  ",
        f"Machine: {lscpu_model()}. Policy windows from {args.phases} deterministic {args.seconds:g} s clip "
        f"episodes per clip (goals `clip`, commands held; the first step left out), against {args.windows} "
        f"reference windows per style ({env.cfg.history} frames of {f} features). AUC: the chance that a policy "
        f"window has the larger value (0.5: no threshold on it alone tells them apart); shift: difference of "
        f"the means over the reference's spread (floored at {STD_FLOOR}); spread ratio: policy over reference.\n",
    ]
    for s, ref in refs.items():
        name = env.style_names[s]
        pol = windows.get(name)
        if pol is None:
            continue
        g = feature_gaps(pol, ref.numpy())
        sep = np.abs(g["auc"] - 0.5)
        auc_all = classifier_auc(torch.as_tensor(pol, dtype=torch.float32), ref.float(), seed=args.seed)
        far = int((sep >= 0.45).sum())
        ratio = g["spread_ratio"]
        lines += [
            f"**{name}** ({len(pol)} policy windows): a classifier on all features, held-out AUC {auc_all:.3f}; "
            f"{far} of {len(sep)} features alone separate the two at AUC below 0.05 or above 0.95; spread ratio "
            f"median {np.median(ratio):.2f}, {int((ratio < 0.5).sum())} of {len(ratio)} features below 0.5.\n",
            "| feature | AUC | shift | spread ratio |",
            "|---|---:|---:|---:|",
        ]
        for k in np.argsort(-sep)[: args.top]:
            lines.append(f"| {feature_name(int(g['index'][k]), f, groups)} | {g['auc'][k]:.3f} | "
                         f"{g['shift'][k]:+.2f} | {g['spread_ratio'][k]:.2f} |")  # fmt: skip
        lines.append("")
    print("\n".join(lines))
    if args.out:
        append_section(lines, args.out)


if __name__ == "__main__":
    main()
