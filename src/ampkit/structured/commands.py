"""``ampkit pose-demo``: the pose-lifting experiment (supervised vs holistic vs per-joint priors)."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import torch
import tyro

from ampkit.structured.lifting import VARIANTS, PoseDemoConfig, run_pose_demo

#: A budget for tests and smoke runs: the same pipeline with fewer windows and steps.
QUICK = {
    "train_windows": 2048,
    "prior_windows": 2048,
    "test_windows": 128,
    "pretrain_steps": 300,
    "finetune_steps": 80,
    "prior_warmup_steps": 30,
}

_COLORS = {"gt": (0, 0, 0), "supervised": (200, 60, 50), "holistic": (60, 120, 200), "per_joint": (40, 160, 80)}


def write_plot(result: dict, path: Path) -> None:
    """Bars of MPJPE, PA-MPJPE and accel error per variant, and one test window's left-wrist x trace (PIL PNG)."""
    from PIL import Image, ImageDraw

    w, h = 900, 380
    img = Image.new("RGB", (w, h), "white")
    dr = ImageDraw.Draw(img)
    metrics = result["metrics"]
    names = [("mpjpe", "MPJPE mm"), ("pa_mpjpe", "PA-MPJPE mm"), ("accel_error", "accel err mm/frame^2")]
    for i, (key, label) in enumerate(names):
        x0, y0, y1 = 30 + 150 * i, 60, 320
        top = max(metrics[v][key] for v in VARIANTS) or 1.0
        dr.text((x0, 30), label, fill="black")
        for k, v in enumerate(VARIANTS):
            val = metrics[v][key]
            bh = (y1 - y0) * val / top
            dr.rectangle((x0 + 40 * k, y1 - bh, x0 + 40 * k + 30, y1), fill=_COLORS[v])
            dr.text((x0 + 40 * k, y1 - bh - 14), f"{1e3 * val:.1f}", fill="black")
    for k, v in enumerate(VARIANTS):  # legend
        dr.rectangle((30 + 120 * k, 345, 42 + 120 * k, 357), fill=_COLORS[v])
        dr.text((48 + 120 * k, 345), v, fill="black")
    # Trace panel.
    px0, px1, py0, py1 = 500, 880, 60, 320
    dr.text((px0, 30), "left wrist x (m), one held-out window", fill="black")
    dr.rectangle((px0, py0, px1, py1), outline=(150, 150, 150))
    traces = result["trace"]
    lo = min(min(t) for t in traces.values())
    hi = max(max(t) for t in traces.values())
    span = (hi - lo) or 1.0
    for name, tr in traces.items():
        pts = [
            (px0 + (px1 - px0) * i / max(len(tr) - 1, 1), py1 - (py1 - py0) * (val - lo) / span)
            for i, val in enumerate(tr)
        ]
        dr.line(pts, fill=_COLORS[name], width=3 if name == "gt" else 2)
    dr.text((px0, py1 + 4), f"{lo:.2f} .. {hi:.2f} m, black = ground truth", fill="black")
    from ampkit.atomic import atomic_write

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: img.save(tmp, format="PNG"), then="run pose-demo again", suffix=".png")


def _progress(enabled: bool) -> tuple[Callable[[str, int], Callable[[], None]], Callable[[], None]]:
    """A rich progress bar factory ``(stage, total) -> tick`` and a closer."""
    if not enabled:
        return (lambda _s, _n: lambda: None), lambda: None
    from rich.progress import Progress

    bar = Progress(transient=False)
    bar.start()

    def stage(name: str, total: int) -> Callable[[], None]:
        task = bar.add_task(name, total=total)
        return lambda: bar.advance(task)

    return stage, bar.stop


def pose_demo(
    json_out: Annotated[bool, tyro.conf.arg(name="json")] = False,
    quick: bool = False,
    plot: Path = Path("pose_demo.png"),
    seed: int = 0,
    threads: int = 1,
) -> None:
    """Pose lifting from noisy 2D: supervised vs + holistic prior vs + per-joint priors (table and plot).

    Args:
        json_out: print one JSON object ``{variant: {mpjpe, pa_mpjpe, accel_error, jitter}}`` (metres).
        quick: a small budget (seconds, for tests); numbers are not meaningful.
        plot: where to write the PNG plot.
        seed: seed of data, initialisation and minibatches.
        threads: torch CPU threads.
    """
    from ampkit.errors import ConfigError
    from ampkit.motion.commands import check_output
    from ampkit.train.commands import check_seed, check_threads

    if threads < 1:
        raise ConfigError(f"--threads must be >= 1, got {threads}")
    check_threads(threads)
    check_seed(seed)
    check_output(plot, "--plot")
    if plot.suffix.lower() != ".png":  # found only after the training otherwise (PIL's unknown file extension)
        raise ConfigError(f"--plot {plot}: the plot is a PNG image; give a file name ending in .png")
    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)
    cfg = PoseDemoConfig(seed=seed, **(QUICK if quick else {}))  # type: ignore[arg-type]
    stage, close = _progress(not json_out)
    t0 = time.perf_counter()
    try:
        result = run_pose_demo(cfg, stage)
    finally:
        close()
    elapsed = time.perf_counter() - t0
    write_plot(result, plot)
    metrics = result["metrics"]
    if json_out:
        print(json.dumps(metrics))
        return
    from rich.console import Console
    from rich.table import Table

    base = metrics["supervised"]
    table = Table(title=f"pose lifting on held-out clips ({cfg.test_windows} windows of {cfg.frames} frames)")
    for col in ("variant", "MPJPE mm", "PA-MPJPE mm", "accel err mm/f^2", "jitter mm/f^3", "accel vs sup", "PA vs sup"):
        table.add_column(col, justify="left" if col == "variant" else "right")
    for v in VARIANTS:
        m = metrics[v]
        table.add_row(
            v,
            *(f"{1e3 * m[k]:.1f}" for k in ("mpjpe", "pa_mpjpe", "accel_error", "jitter")),
            f"{100 * (m['accel_error'] / base['accel_error'] - 1):+.1f}%",
            f"{100 * (m['pa_mpjpe'] / base['pa_mpjpe'] - 1):+.1f}%",
        )
    con = Console()
    if con.width < 100:  # pipes and narrow terminals: keep the variant names and columns whole
        con = Console(width=100)
    con.print(table)
    con.print(f"{elapsed:.0f} s on {threads} thread(s), load {os.getloadavg()[0]:.2f}; plot: {plot}")
