"""Rendered frames written as a video.

``.mp4`` (H.264 through the encoder inside the PyAV wheel) or ``.gif`` (Pillow), with the first frames
optionally saved as PNGs; :mod:`ampkit.eval.render` makes the frames.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ampkit.atomic import atomic_write
from ampkit.errors import ConfigError

VIDEO_SUFFIXES = (".mp4", ".gif")
GIF_MAX_FPS = 50.0
"""The highest frame rate a GIF is written at (delays of two hundredths of a second)."""


def write_video(
    frames: Iterable[np.ndarray],
    path: str | Path,
    fps: float = 30.0,
    total: int | None = None,
    png_dir: str | Path | None = None,
    num_png: int = 0,
    progress: bool = True,
) -> int:
    """Encode ``[H, W, 3]`` uint8 frames to ``.mp4`` (H.264, yuv420p) or ``.gif``; returns the frames taken.

    A GIF's delays are whole hundredths of a second spread to last the frames' time (30 fps: 3, 3, 4, ...);
    above :data:`GIF_MAX_FPS` it keeps every ``ceil(fps / 50)``-th frame (players show shorter delays as 1/10 s).

    Args:
        frames: the frames, consumed once (a generator renders while it encodes).
        path: output file; the suffix picks the format.
        fps: frames per second.
        total: number of frames, for the progress bar.
        png_dir: where the first ``num_png`` frames are also saved as ``frame_000.png``, ...
        num_png: how many leading frames to save as PNG.
        progress: show a progress bar.
    """
    from PIL import Image
    from rich.progress import Progress

    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ConfigError(f"{path}: unsupported video type {path.suffix!r}; use one of {VIDEO_SUFFIXES}")
    if not fps > 0:
        raise ConfigError(f"fps must be > 0, got {fps}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if png_dir is not None:
        Path(png_dir).mkdir(parents=True, exist_ok=True)
    gif_every = math.ceil(fps / GIF_MAX_FPS)
    count = 0

    def write(tmp: str) -> None:  # into a temporary file of the same type, renamed over path when whole
        nonlocal count
        gif: list[Any] = []
        container: Any = None
        stream: Any = None
        with Progress(disable=not progress, transient=True) as bar:
            task = bar.add_task(f"rendering {path.name}", total=total)
            for frame in frames:
                if png_dir is not None and count < num_png:
                    Image.fromarray(frame).save(Path(png_dir) / f"frame_{count:03d}.png")
                if path.suffix.lower() == ".gif":
                    if count % gif_every == 0:
                        gif.append(Image.fromarray(frame).convert("P", palette=Image.Palette.ADAPTIVE))
                else:
                    if container is None:
                        container, stream = _open_mp4(Path(tmp), fps, frame.shape[1], frame.shape[0])
                    _encode(container, stream, frame)
                count += 1
                bar.advance(task)
        if count == 0:
            raise ConfigError(f"{path}: no frames to write")
        if gif:  # Pillow keeps identical frames with disposal 1; it takes delays in ms and stores hundredths
            ends = np.round(np.arange(len(gif) + 1) * 100.0 * gif_every / fps)
            delays = [int(d) * 10 for d in np.diff(ends)]
            gif[0].save(tmp, save_all=True, append_images=gif[1:], duration=delays, loop=0, disposal=1)
        if container is not None:
            _encode(container, stream, None)
            container.close()

    atomic_write(path, write, then="render it again", suffix=".tmp" + path.suffix)
    return count


def _open_mp4(path: Path, fps: float, width: int, height: int) -> tuple[Any, Any]:
    import av

    container = av.open(str(path), mode="w")
    stream = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
    stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
    stream.options = {"crf": "20", "preset": "veryfast"}
    return container, stream


def _encode(container: Any, stream: Any, frame: np.ndarray | None) -> None:
    import av

    vf = None if frame is None else av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
    for packet in stream.encode(vf):
        container.mux(packet)
