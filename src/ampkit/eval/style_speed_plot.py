"""Each commanded style's speed towards its goals over training, as a share of its target speed (an image).

A multi-style run logs ``task/<style>/speed_along`` and ``task/<style>/target_speed`` every iteration
(:mod:`ampkit.envs.character_multistyle`). Their ratio tells, during training and without a
discriminator, whether a style moves at what it is asked for or has learnt to stand still.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ampkit.eval.figures import save_figure


def style_speed_ratios(
    metrics: Mapping[str, np.ndarray], names: Sequence[str], window: int = 1
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each style's logged speed over its target speed, as a trailing mean over ``window`` iterations.

    Args:
        metrics: ``{"step": [T], "task/<name>/speed_along": [T], "task/<name>/target_speed": [T], ...}``
            (:func:`ampkit.eval.plots.read_metrics`; NaN where a line lacks the field).
        names: the styles to take; one without both fields is left out.
        window: iterations in each mean; speeds and targets are averaged separately, then divided.

    Returns:
        ``{name: (steps [T'], ratio [T'])}`` over the iterations where both are finite and the mean
        target is positive, each at the last step of its window.
    """
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    kernel = np.ones(window) / window
    for name in names:
        along, target = metrics.get(f"task/{name}/speed_along"), metrics.get(f"task/{name}/target_speed")
        if along is None or target is None:
            continue
        ok = np.isfinite(along) & np.isfinite(target)
        if ok.sum() < window:
            continue
        a = np.convolve(along[ok], kernel, mode="valid")
        t = np.convolve(target[ok], kernel, mode="valid")
        steps = np.asarray(metrics["step"])[ok][window - 1 :]
        keep = t > 0
        out[name] = (steps[keep], a[keep] / t[keep])
    return out


def style_speed_figure(metrics: Mapping[str, np.ndarray], names: Sequence[str], title: str, window: int = 20) -> Any:
    """A matplotlib figure: one line per style, speed over target speed against env steps, 1 and 1 +- 15% marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    for name, (steps, ratio) in style_speed_ratios(metrics, names, window).items():
        ax.plot(steps, ratio, label=name)
    ax.axhline(1.0, color="grey", linewidth=1)
    for y in (0.85, 1.15):
        ax.axhline(y, color="grey", linestyle=":", linewidth=1)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"speed towards goal / target\n(mean of {window} iterations)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


def save_style_speed_image(path: str | Path, *args: Any, **kwargs: Any) -> Path:
    """:func:`style_speed_figure` written to ``path`` (.png); returns the path."""
    return save_figure(style_speed_figure(*args, **kwargs), path)
