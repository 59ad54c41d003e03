"""Commanded against achieved velocity of a heading episode, as a figure and as a panel beside video frames.

The figure has two rows over time: the speed along the goal direction beside the goal speed, and
the direction of the centre-of-mass velocity beside the goal direction. :func:`figure_panel`
turns it into an image and a map from time to pixel column, so that :func:`beside` can put it
next to each video frame with a cursor at that frame's time.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ampkit.errors import ConfigError
from ampkit.eval.figures import save_figure

#: Below this speed (m/s) the velocity's direction is not drawn (it is noise while standing).
MIN_SPEED_FOR_DIRECTION = 0.2


def direction_deg(v: np.ndarray) -> np.ndarray:
    """``[T]`` direction of ``v [T, 2]`` in degrees about z, unwrapped (no jumps of 360)."""
    return np.rad2deg(np.unwrap(np.arctan2(v[:, 1], v[:, 0])))


def velocity_figure(
    t: np.ndarray, target_dir: np.ndarray, target_speed: np.ndarray, com_vel: np.ndarray, title: str = ""
) -> Any:
    """A matplotlib figure: goal and achieved speed along the goal (top), goal and velocity direction (bottom).

    Args:
        t: ``[T]`` seconds.
        target_dir: ``[T, 2]`` unit goal directions.
        target_speed: ``[T]`` goal speeds (m/s).
        com_vel: ``[T, 2]`` horizontal centre-of-mass velocities (m/s).
        title: the figure's title.
    """
    n = len(t)
    if target_dir.shape != (n, 2) or target_speed.shape != (n,) or com_vel.shape != (n, 2):
        raise ConfigError(f"velocity_figure: need t [T], target_dir [T, 2], target_speed [T], com_vel [T, 2] with "
                          f"T = {n}; got {target_dir.shape}, {target_speed.shape}, {com_vel.shape}")  # fmt: skip
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_s, ax_d) = plt.subplots(2, 1, figsize=(5.0, 4.0), sharex=True)
    ax_s.plot(t, target_speed, color="tab:green", lw=2, label="commanded")
    ax_s.plot(t, np.sum(com_vel * target_dir, axis=1), color="tab:orange", lw=1, label="along the goal")
    ax_s.set_ylabel("speed (m/s)")
    ax_s.legend(loc="upper left", fontsize=7)
    goal = direction_deg(target_dir)
    got = direction_deg(com_vel)
    got += 360.0 * np.round((goal - got) / 360.0)  # the velocity's turn nearest the goal's
    got[np.linalg.norm(com_vel, axis=1) < MIN_SPEED_FOR_DIRECTION] = np.nan
    ax_d.plot(t, goal, color="tab:green", lw=2, label="commanded")
    ax_d.plot(t, got, color="tab:orange", lw=1, label=f"velocity (speed >= {MIN_SPEED_FOR_DIRECTION} m/s)")
    ax_d.set_ylabel("direction (deg)")
    ax_d.set_xlabel("time (s)")
    ax_d.legend(loc="upper left", fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def figure_panel(fig: Any, height: int) -> tuple[np.ndarray, Callable[[float], int], tuple[int, int]]:
    """``(image [height, W, 3] uint8, time -> pixel column, (top row, bottom row) of the axes)``.

    For a figure whose axes share time as x, drawn at ``height`` pixels (its aspect kept; ``W``
    even); the column map uses the first axes' x range and position. The figure is closed.
    """
    import matplotlib.pyplot as plt

    w_in, h_in = fig.get_size_inches()
    fig.set_dpi(height / h_in)
    fig.set_size_inches(w_in, h_in)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    ax = fig.axes[0]
    x0, x1 = ax.get_xlim()
    box = ax.get_position()  # figure fractions, y up
    bottom = fig.axes[-1].get_position().y0
    width = img.shape[1]
    rows = (int((1 - box.y1) * height), int(np.ceil((1 - bottom) * height)))
    plt.close(fig)
    img = img[:height, : width - width % 2]

    def column(t: float) -> int:
        f = box.x0 + (box.x1 - box.x0) * (t - x0) / (x1 - x0)
        return int(np.clip(round(f * width), 0, img.shape[1] - 1))

    return img, column, rows


def beside(frame: np.ndarray, panel: np.ndarray, column: int, rows: tuple[int, int] | None = None) -> np.ndarray:
    """``frame [H, W, 3]`` with ``panel [H', W', 3]`` to its right (padded white to ``H``).

    A red cursor three pixels wide (H.264's half-resolution colour keeps it red) is drawn at
    ``column`` over the panel's ``rows`` (None: all of them).
    """
    h = frame.shape[0]
    if panel.shape[0] > h:
        raise ConfigError(f"panel of {panel.shape[0]} rows beside a frame of {h}")
    right = np.full((h, panel.shape[1], 3), 255, dtype=np.uint8)
    top = (h - panel.shape[0]) // 2
    right[top : top + panel.shape[0]] = panel
    r0, r1 = rows if rows is not None else (0, panel.shape[0])
    right[top + r0 : top + r1, max(0, column - 1) : column + 2] = (200, 30, 30)
    return np.concatenate([frame, right], axis=1)


def save_velocity_plot(fig: Any, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (PNG) and close it."""
    return save_figure(fig, path, dpi=120)
