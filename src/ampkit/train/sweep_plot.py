"""The style-weight sweep's plot: every metric of its table against the style weight, with error bars.

One panel per metric that every weight's row has: style fidelity (style distance, log scale; DTW pose
error), the task (task return; speed along the heading where the task has one), falls (fall rate in the
episodes from the clip, falls per reset in the task's) and each safety term (``safety/*``), so that a
trade-off, and what more style costs in safety, can be read off one figure (``sweep.png``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

PANELS = (
    ("style_distance", "style distance to the reference\n(lower: more faithful)", True),
    ("pose_error_dtw", "DTW pose error (m)", False),
    ("speed_ratio", "speed ratio (policy / clip)", False),
    ("task_return", "task return", False),
    ("task/speed_along", "speed along the commanded heading (m/s)", False),
    ("fall_rate", "fall rate (clip episodes)", False),
    ("reset_fall_rate", "falls per reset (task episodes)", False),
)
"""(metric, axis label, log scale) of the panels drawn where the rows have them; ``safety/*`` follow."""

NONNEGATIVE = ("style_distance", "pose_error_dtw", "speed_ratio", "fall_rate", "reset_fall_rate")
"""Metrics that cannot be below 0; so are the ``safety/*`` magnitudes (all but ``safety/reward``)."""


def nonnegative(key: str) -> bool:
    """Whether metric ``key`` cannot be below 0 (its error bars then stop at 0)."""
    return key in NONNEGATIVE or (key.startswith("safety/") and key != "safety/reward")


def panel_keys(rows: list[dict[str, Any]]) -> list[str]:
    """The metrics that get a panel: those of :data:`PANELS`, then the ``safety/*`` terms, that every row has."""
    safety = {k for r in rows for k in r if k.startswith("safety/") and not k.endswith("_std")}
    keys = [k for k, _, _ in PANELS] + sorted(safety)
    return [k for k in keys if rows and all(isinstance(r.get(k), (int, float)) for r in rows)]


def error_bars(
    y: list[float], std: list[float | None], log: bool, floor: bool = False
) -> tuple[list[float], list[float]]:
    """``(below, above)`` error-bar lengths: one std each way (0 for one seed).

    On a log axis a bar that would reach 0 or below stops at a tenth of the mean, so that it stays on the axis;
    with ``floor`` (a metric that cannot be negative) a bar on a linear axis stops at 0 (the std is in the table).
    """
    up = [s or 0.0 for s in std]
    if log:
        down = [min(s, 0.9 * v) if s >= v else s for v, s in zip(y, up, strict=True)]
    elif floor:
        down = [min(s, max(v, 0.0)) for v, s in zip(y, up, strict=True)]
    else:
        down = up
    return down, up


def seeds_title(rows: list[dict[str, Any]]) -> str:
    """The figure's title: how many seeds the error bars are over (a range where the weights differ)."""
    n = sorted({len(r.get("seeds") or [None]) for r in rows}) or [1]
    if n[-1] < 2:
        return "style-weight trade-off"
    over = f"{n[0]}" if n[0] == n[-1] else f"{n[0]}-{n[-1]}"
    return f"style-weight trade-off (error bars: std over {over} seeds" + (", none for one)" if n[0] == 1 else ")")


def sweep_figure(rows: list[dict[str, Any]]) -> Any:
    """A matplotlib figure, one panel per :func:`panel_keys` metric: its mean per weight, error bars ``k_std``.

    ``rows``: one per style weight, as :func:`ampkit.train.sweep.aggregate` makes them (``w_style``,
    ``seeds``, ``k`` and ``k_std``, the latter None for one seed).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = panel_keys(rows)
    labels = {k: (label, log) for k, label, log in PANELS}
    ncols = min(3, len(keys)) or 1
    nrows = max(1, math.ceil(len(keys) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.2 * nrows), squeeze=False)
    w = [r["w_style"] for r in rows]
    for ax, k in zip(axes.flat, keys, strict=False):
        label, log = labels.get(k, (f"{k} (mean per step)", False))
        y = [r[k] for r in rows]
        bars = error_bars(y, [r.get(f"{k}_std") for r in rows], log, floor=nonnegative(k))
        ax.errorbar(w, y, yerr=bars, fmt="o-", capsize=3)
        ax.set_title(k, fontsize=9)
        ax.set_ylabel(label, fontsize=8)
        ax.set_xlabel("w_style (w_task = 1 - w_style)", fontsize=8)
        if log and all(v > 0 for v in y):
            ax.set_yscale("log")
    for ax in list(axes.flat)[len(keys) :]:
        ax.set_visible(False)
    fig.suptitle(seeds_title(rows))
    fig.tight_layout()
    return fig


def save_sweep_figure(rows: list[dict[str, Any]], path: Path) -> Path:
    """Draw :func:`sweep_figure` of ``rows`` into ``path`` (PNG); returns ``path``."""
    import matplotlib.pyplot as plt

    fig = sweep_figure(rows)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
