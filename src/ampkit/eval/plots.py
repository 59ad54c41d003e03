"""Learning curves of a run (rewards, discriminator accuracy, pose error, ...) from its ``metrics.jsonl``.

The metrics file holds one JSON object per line with an integer ``"step"`` (environment
steps) and scalar fields. Every numeric field is plotted against the step, in panels: the
known quantities first (rewards, discriminator accuracy, pose error, style distance, episode
statistics), then the remaining fields grouped by their ``group/`` prefix.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ampkit.errors import ConfigError
from ampkit.eval.figures import save_figure

METRICS_NAME = "metrics.jsonl"
PLOT_NAME = "learning_curves.png"

#: ``(title, y-axis label, does this field belong here)``, in panel order; a field goes to the first match.
PANELS: tuple[tuple[str, str, Callable[[str], bool]], ...] = (
    ("rewards", "reward per step", lambda k: "reward" in k),
    ("discriminator accuracy", "accuracy", lambda k: "acc" in k and "disc" in k),
    ("pose error (DTW)", "metres", lambda k: "pose" in k or "dtw" in k or "mpjpe" in k),
    ("travel and tempo (ratio to the clip)", "ratio", lambda k: k.endswith(("speed_ratio", "cadence_ratio"))),
    ("style distance (Fréchet)", "distance", lambda k: "style_distance" in k and "style_distance/" not in k),
    ("foot skate", "m/s", lambda k: "foot_skate" in k),
    ("episodes", "value", lambda k: k.startswith("episode") or "fall_rate" in k or "task_return" in k),
)


def read_metrics(path: str | Path) -> dict[str, np.ndarray]:
    """The numeric series of a metrics file: ``{"step": [N], field: [N]}`` (NaN where a row lacks a field).

    A run resumed from an earlier checkpoint appends rows whose step goes back: rows logged
    after that checkpoint and before the resume are dropped, so each step appears once. A
    last line cut short (a run killed while writing) is ignored.

    Raises:
        ConfigError: the file is missing or empty, or a line (not the last) is not a JSON object with a numeric step.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no metrics file; train with `ampkit train --run-dir DIR` to write one")
    lines = path.read_text().splitlines()
    rows: list[dict[str, Any]] = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            if n == len(lines):
                break
            raise ConfigError(f"{path}:{n}: not a JSON object ({e.msg}); each line must be one object") from e
        if not isinstance(row, dict) or not isinstance(row.get("step"), int | float) or isinstance(row["step"], bool):
            raise ConfigError(f'{path}:{n}: each line needs a numeric "step" field')
        while rows and rows[-1]["step"] >= row["step"]:
            rows.pop()  # a resume rewound the run: the newer rows replace these
        rows.append(row)
    if not rows:
        raise ConfigError(f"{path}: no metrics rows")
    keys = [k for k in dict.fromkeys(k for r in rows for k in r) if k != "step"]

    def num(v: Any) -> float:
        return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan

    out = {"step": np.array([float(r["step"]) for r in rows])}
    for k in keys:
        col = np.array([num(r.get(k)) for r in rows])
        if np.isfinite(col).any():
            out[k] = col
    return out


def group_fields(fields: list[str]) -> list[tuple[str, str, list[str]]]:
    """Assign fields to panels: ``[(title, y label, fields)]``, known panels first, then one per prefix."""
    panels: list[tuple[str, str, list[str]]] = [(t, y, []) for t, y, _ in PANELS]
    extra: dict[str, list[str]] = {}
    for f in fields:
        for (_, _, match), (_, _, members) in zip(PANELS, panels, strict=True):
            if match(f):
                members.append(f)
                break
        else:
            extra.setdefault(f.split("/", 1)[0] if "/" in f else "other", []).append(f)
    return [p for p in panels if p[2]] + [(g, "value", m) for g, m in extra.items()]


def learning_curve_figure(metrics: dict[str, np.ndarray], title: str = "") -> Any:
    """A matplotlib figure with one panel per field group (two columns), each field a line over steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = group_fields([k for k in metrics if k != "step"])
    if not panels:
        raise ConfigError("no numeric metrics to plot besides the step")
    cols = 2 if len(panels) > 1 else 1
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 3.2 * rows), squeeze=False)
    step = metrics["step"]
    for ax, (name, ylabel, fields) in zip(axes.ravel(), panels, strict=False):
        for f in fields:
            ok = np.isfinite(metrics[f])
            ax.plot(step[ok], metrics[f][ok], label=f, marker="." if ok.sum() < 30 else None)
        if name == "discriminator accuracy":
            ax.set_ylim(-0.02, 1.02)
            ax.axhline(0.5, color="grey", lw=0.8, ls="--")
        ax.set_title(name)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes.ravel()[len(panels) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_learning_curves(run_dir: str | Path, output: str | Path | None = None) -> Path:
    """Write the learning-curve PNG of a run directory (default ``run_dir/learning_curves.png``) and return its path.

    Raises:
        ConfigError: the run directory has no readable ``metrics.jsonl``.
    """
    run_dir = Path(run_dir)
    out = Path(output) if output is not None else run_dir / PLOT_NAME
    return save_figure(learning_curve_figure(read_metrics(run_dir / METRICS_NAME), title=run_dir.name), out)


def plot_logged_curves(run_dir: str | Path) -> Path | None:
    """:func:`plot_learning_curves` where the run has logged metrics; None (nothing written) where none are yet."""
    metrics = Path(run_dir) / METRICS_NAME
    return plot_learning_curves(run_dir) if metrics.is_file() and metrics.stat().st_size else None
