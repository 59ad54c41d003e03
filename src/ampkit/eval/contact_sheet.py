"""Contact sheets: frames of a rendered motion at a fixed interval, tiled into one PNG.

A person judging a motion at a glance (a skill-table row, a README figure) wants one image, not a
video. :func:`tile` is the pure layout; :func:`contact_sheet` renders the motion (beside its
reference, as :func:`ampkit.eval.render.render_video` does) and keeps one frame every ``every_s``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ampkit.characters.spec import CharacterSpec
from ampkit.errors import ConfigError
from ampkit.eval.render import MotionRenderer, RenderConfig, states_to_qpos
from ampkit.state import BodyState


def sheet_indices(num_frames: int, fps: float, every_s: float) -> list[int]:
    """Frame numbers ``0, round(every_s * fps), 2 * ...`` below ``num_frames``."""
    if num_frames < 1 or fps <= 0 or every_s <= 0:
        raise ConfigError(f"contact sheet: need frames >= 1, fps > 0, every_s > 0 (got {num_frames}, {fps}, {every_s})")
    step = max(1, round(every_s * fps))
    return list(range(0, num_frames, step))


def tile(frames: np.ndarray, cols: int, pad: int = 4, fill: int = 255) -> np.ndarray:
    """Tile ``frames [N, H, W, C]`` uint8 row by row into ``[R*H + (R-1)*pad, K*W + (K-1)*pad, C]``.

    ``K = min(cols, N)`` columns and ``R = ceil(N / K)`` rows; gaps and the empty cells of the last
    row are ``fill``. Frame ``i`` lies at row ``i // K``, column ``i % K``.
    """
    if frames.ndim != 4 or len(frames) == 0 or cols < 1 or pad < 0:
        raise ConfigError(f"tile: need [N, H, W, C] frames, N >= 1, cols >= 1, pad >= 0 (got {frames.shape}, {cols})")
    n, h, w, c = frames.shape
    k = min(cols, n)
    r = -(-n // k)
    out = np.full((r * h + (r - 1) * pad, k * w + (k - 1) * pad, c), fill, dtype=frames.dtype)
    for i, f in enumerate(frames):
        y, x = (i // k) * (h + pad), (i % k) * (w + pad)
        out[y : y + h, x : x + w] = f
    return out


def contact_sheet(
    character: CharacterSpec,
    motion: BodyState,
    path: str | Path,
    reference: BodyState | None = None,
    fps: float = 30.0,
    every_s: float = 1.0,
    cols: int = 5,
    config: RenderConfig | None = None,
    period: float | None = None,
) -> int:
    """Render ``motion`` (beside ``reference``) and write one frame every ``every_s`` s, tiled, to a PNG.

    ``period`` is the reference clip's cycle in seconds (see ``RenderConfig.anchor``).

    Returns:
        The number of frames on the sheet.

    Raises:
        RenderError: no offscreen OpenGL. ConfigError: ``path`` is not a .png.
    """
    from PIL import Image

    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ConfigError(f"{path}: a contact sheet is written as .png")
    cfg = config or RenderConfig(width=320, height=240)
    with MotionRenderer(character, cfg) as r:
        q = states_to_qpos(character, r.model, motion)
        ref = None if reference is None else states_to_qpos(character, r.model, reference)
        n = len(q) if ref is None else min(len(q), len(ref))
        keep = set(sheet_indices(n, fps, every_s))
        picked = [f for i, f in enumerate(r.frames(q[:n], None if ref is None else ref[:n], fps, period)) if i in keep]
    Image.fromarray(tile(np.stack(picked), cols)).save(path)
    return len(picked)
