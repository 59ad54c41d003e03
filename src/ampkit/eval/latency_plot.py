"""The distribution of style-switch latencies as an image: one empirical CDF per style switched into."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ampkit.eval.figures import save_figure


def latency_cdf(latencies: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The empirical CDF of ``latencies [N]`` seconds as steps: sorted finite values ``[K]`` and the share ``[K]``.

    The share at value ``k`` counts every latency at or below it over all ``N`` (``inf``, never recognised,
    counts in ``N`` only, so the curve ends at the recognised share). Ties give one step each.
    """
    v = np.sort(np.asarray([x for x in latencies if math.isfinite(x)], dtype=np.float64))
    return v, np.arange(1, v.size + 1, dtype=np.float64) / max(len(latencies), 1)


def into(latency: Mapping[str, Sequence[float]]) -> dict[str, list[float]]:
    """Pool ``{"a->b": [N] seconds}`` by the style switched into: ``{"b": [every latency into b]}``, in order seen."""
    out: dict[str, list[float]] = {}
    for pair, xs in latency.items():
        out.setdefault(pair.split("->", 1)[1], []).extend(float(x) for x in xs)
    return out


def latency_figure(latency: Mapping[str, Sequence[float]], horizon_s: float, title: str) -> Any:
    """A matplotlib figure: per style switched into, the share of switches recognised within t seconds.

    ``latency`` is ``switch_latencies``' ``{"a->b": [N] seconds}``; ``horizon_s`` the time each switch was
    watched (the x axis' end; a curve below 1 there: switches never recognised). A dotted line marks 1 s.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for name, xs in into(latency).items():
        v, share = latency_cdf(xs)
        end = share[-1:] if v.size else [0.0]  # the curve runs on flat to the horizon
        x, y = np.concatenate([[0.0], v, [horizon_s]]), np.concatenate([[0.0], share, end])
        ax.step(x, y, where="post", label=f"into {name} ({len(xs)} switches)")
    ax.axvline(1.0, color="grey", linestyle=":", linewidth=1)
    ax.set_xlim(0.0, horizon_s)
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel("seconds after the switch")
    ax.set_ylabel("share recognised as the new style")
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


def save_latency_image(path: str | Path, *args: Any, **kwargs: Any) -> Path:
    """:func:`latency_figure` written to ``path`` (.png); returns the path."""
    return save_figure(latency_figure(*args, **kwargs), path)
