"""How each commanded style's training went: its log's first, middle and last tenth side by side.

A multi-style run logs, per iteration and per style, its discriminator's accuracy on the policy's
windows (``disc/style{s}/acc_fake``), the style reward paid under that command (``reward/style{s}``)
and the speed towards its goals over the target (``task/<name>/speed_along``, ``.../target_speed``).
Read at three points of training they say which style its discriminator beats, and whether a style
was still changing when the budget ran out (it had not converged).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

FIELDS = ("disc_acc_policy", "style_reward", "speed_ratio")
"""The per-style quantities of :func:`style_tenths`, in table order."""


def tenths(values: np.ndarray) -> tuple[float, float, float]:
    """Means of ``values`` ``[T]`` over the first, the middle and the last tenth of its ``T`` entries.

    Each tenth is ``max(1, T // 10)`` entries; the middle one starts at ``(T - k) // 2``. NaN entries (an
    iteration that did not log the field) are skipped; a tenth with none finite is NaN, and so is all of it
    for ``T = 0``.
    """
    n = len(values)
    if n == 0:
        return (float("nan"),) * 3
    k = max(1, n // 10)
    mid = (n - k) // 2

    def mean(p: np.ndarray) -> float:
        return float(np.nanmean(p)) if np.isfinite(p).any() else float("nan")

    return mean(values[:k]), mean(values[mid : mid + k]), mean(values[n - k :])


def style_tenths(
    metrics: Mapping[str, np.ndarray], names: Sequence[str]
) -> dict[str, dict[str, tuple[float, float, float]]]:
    """Each style's :data:`FIELDS` over the first, middle and last tenth of training.

    Args:
        metrics: a run's log as ``{field: [T]}`` (:func:`ampkit.eval.plots.read_metrics`).
        names: the ``S`` style names, in command order (style ``s`` is ``names[s]``); one style reads the
            unindexed ``disc/acc_fake`` and ``reward/style``.

    Returns:
        ``{name: {field: (first, middle, last)}}``; NaN where the log lacks the field (a data-free style has
        no discriminator; logs before 2026-12-24 have no per-style style reward). The speed ratio of a tenth
        is its mean speed over its mean target.
    """
    nan = np.full(len(metrics.get("step", ())), np.nan)
    many = len(names) > 1
    out = {}
    for s, name in enumerate(names):
        acc = metrics.get(f"disc/style{s}/acc_fake" if many else "disc/acc_fake", nan)
        reward = metrics.get(f"reward/style{s}" if many else "reward/style", nan)
        a = tenths(metrics.get(f"task/{name}/speed_along", nan))
        t = tenths(metrics.get(f"task/{name}/target_speed", nan))
        ratio = tuple(x / y if y > 0 else float("nan") for x, y in zip(a, t, strict=True))
        out[name] = {
            "disc_acc_policy": tenths(acc),
            "style_reward": tenths(reward),
            "speed_ratio": (ratio[0], ratio[1], ratio[2]),
        }
    return out


def style_tenths_lines(metrics: Mapping[str, np.ndarray], names: Sequence[str]) -> list[str]:
    """:func:`style_tenths` as a markdown table (``first / middle / last`` in each cell, ``-`` for NaN)."""

    def cell(v: tuple[float, float, float]) -> str:
        return " / ".join("-" if not np.isfinite(x) else f"{x:.3g}" for x in v)

    table = style_tenths(metrics, names)
    lines = [
        "| style | discriminator's accuracy on the policy's windows | style reward | speed along the goal / target |",
        "|---|---:|---:|---:|",
    ]
    for name, row in table.items():
        lines.append(f"| {name} | " + " | ".join(cell(row[f]) for f in FIELDS) + " |")
    return lines
