"""Offscreen rendering speed: frames/s of MotionRenderer (and with the mp4/gif encoder) on humanoid walk.

For each resolution and layout, renders ``--frames`` frames of humanoid3d_walk (the clip alone,
the clip beside itself in one scene, and the split two-panel layout), then the same frames
through ``write_video`` to .mp4 and .gif. Setup (model, GL context) is timed separately. Usage::

    .venv/bin/python benchmarks/render_speed.py --frames 90 --json
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import torch

from ampkit.eval import render as rd
from ampkit.eval import video as vid
from ampkit.motion.clip import load_clip
from ampkit.motion.library import MotionLibrary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=90)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    clip = load_clip("humanoid3d_walk")
    lib = MotionLibrary([clip], dtype=torch.float64)
    n = args.frames
    states = lib.sample(torch.zeros(n, dtype=torch.long), torch.arange(n, dtype=torch.float64) / 30.0)
    rows = []
    for w, h in ((320, 240), (640, 360)):
        for layout, with_ref in (("overlay", False), ("overlay", True), ("split", True)):
            t0 = time.perf_counter()
            r = rd.MotionRenderer(clip.character, rd.RenderConfig(width=w, height=h, layout=layout))
            q = rd.states_to_qpos(clip.character, r.model, states)
            t1 = time.perf_counter()
            frames = list(r.frames(q, q if with_ref else None))
            t2 = time.perf_counter()
            r.close()
            enc = {}
            with tempfile.TemporaryDirectory() as d:
                for ext in ("mp4", "gif"):
                    t3 = time.perf_counter()
                    vid.write_video(iter(frames), Path(d) / f"v.{ext}", 30.0, progress=False)
                    enc[ext] = n / (time.perf_counter() - t3)
            rows.append({
                "size": f"{w}x{h}", "layout": layout, "reference": with_ref, "setup_s": round(t1 - t0, 3),
                "render_fps": round(n / (t2 - t1), 1), "mp4_encode_fps": round(enc["mp4"], 1),
                "gif_encode_fps": round(enc["gif"], 1),
            })  # fmt: skip
    backend = os.environ.get("MUJOCO_GL")
    if args.json:
        print(json.dumps({"backend": backend, "frames": n, "rows": rows}))
        return
    print(f"backend MUJOCO_GL={backend}, {n} frames of humanoid3d_walk")
    for row in rows:
        print(row)


if __name__ == "__main__":
    main()
