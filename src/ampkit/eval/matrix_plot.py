"""A labelled matrix as an image: the multi-style confusion and style-distance matrices (rows commanded)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ampkit.errors import ConfigError
from ampkit.eval.figures import save_figure


def matrix_figure(
    m: Sequence[Sequence[float | None]] | np.ndarray,
    rows: Sequence[str],
    cols: Sequence[str],
    title: str,
    xlabel: str = "recognised",
    ylabel: str = "commanded",
    fmt: str = ".2f",
) -> Any:
    """A matplotlib figure of ``m [R, C]`` as a heat map, each cell written out (``None``/NaN cells: "-").

    Args:
        m: the matrix; rows ``rows``, columns ``cols``.
        rows: ``R`` row labels.
        cols: ``C`` column labels.
        title: the figure's title.
        xlabel: the column axis' label.
        ylabel: the row axis' label.
        fmt: format of the numbers in the cells.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = np.array([[np.nan if v is None else float(v) for v in row] for row in m], dtype=np.float64)
    if a.shape != (len(rows), len(cols)):
        raise ConfigError(f"matrix of shape {a.shape} for {len(rows)} row and {len(cols)} column labels")
    fig, ax = plt.subplots(figsize=(1.2 + 1.1 * len(cols), 1.0 + 0.9 * len(rows)))
    finite = a[np.isfinite(a)]
    hi = float(finite.max()) if finite.size else 1.0
    ax.imshow(np.nan_to_num(a, nan=0.0), cmap="Blues", vmin=0.0, vmax=hi if hi > 0 else 1.0)
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            v = a[i, j]
            dark = np.isfinite(v) and v > 0.6 * hi
            ax.text(j, i, "-" if not np.isfinite(v) else format(v, fmt), ha="center", va="center",
                    color="white" if dark else "black")  # fmt: skip
    ax.set_xticks(range(len(cols)), labels=list(cols))
    ax.set_yticks(range(len(rows)), labels=list(rows))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def save_matrix_image(path: str | Path, *args: Any, **kwargs: Any) -> Path:
    """:func:`matrix_figure` written to ``path`` (.png); returns the path."""
    return save_figure(matrix_figure(*args, **kwargs), path)
