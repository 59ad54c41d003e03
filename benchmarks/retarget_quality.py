"""Retargeting quality per clip (issue 17): every Laikago clip onto the A1, every humanoid clip through a foreign BVH.

1. **Laikago -> A1**: each Laikago clip (``laikago_walk`` and motion_imitation's dog clips) retargeted
   onto the Unitree A1 with the built-in body map, at 30 fps.
2. **Humanoid through Mixamo names**: each shipped humanoid clip exported as BVH (``ampkit motion export``),
   its bones renamed as Mixamo names them, then retargeted back onto the humanoid from the BVH's joint
   positions and its feet's orientations (no other rotation copied; wrists from the End Sites through a
   map file), so the result can be compared with the clip itself: the body-position error against the
   clip before clean-up measures the IK.

Per clip: key-body error against the IK targets after IK and after clean-up (mm, mean / max), foot skate
(mm/s) and penetration (mean and deepest, mm) before and after clean-up, joint-limit violations, and for
(1) the share of its speed that the clip would keep if its planted feet gripped (``ampkit motion info``'s
stance line) before and after, for (2) the position error against the original clip. Writes a markdown
section to ``--out``. Usage::

    .venv/bin/python benchmarks/retarget_quality.py --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.progress import track

from ampkit.characters import get_character
from ampkit.motion.clip import load_clip, shipped_clips
from ampkit.motion.commands import clip_stance, export_arrays, motion_export
from ampkit.motion.formats import dog_json
from ampkit.motion.formats.bvh import read_bvh
from ampkit.retarget.names import body_map
from ampkit.retarget.pipeline import LAIKAGO_TO_A1, retarget_clip
from ampkit.retarget.report import retarget_report
from ampkit.retarget.source import clip_poses, resample_source, source_from_bvh, source_from_clip

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import append_section, lscpu_model, uptime  # noqa: E402

_SIDES = (("right", "Right"), ("left", "Left"))
MIXAMO = {"root": "Hips", "chest": "Spine1", "neck": "Neck"} | {
    f"{s}_{b}": f"{S}{n}"
    for s, S in _SIDES
    for b, n in (("hip", "UpLeg"), ("knee", "Leg"), ("ankle", "Foot"), ("shoulder", "Arm"), ("elbow", "ForeArm"))
}


def row(name: str, rep: dict, extra: str = "") -> str:
    """One markdown row of a report (lengths in mm)."""
    mm = {k: 1e3 * v for k, v in rep.items() if isinstance(v, float)}
    skate = f"{mm['foot_skate_before']:.1f} → {mm['foot_skate_after']:.1f}"
    pen = (f"{mm['penetration_before']:.2f} ({mm['penetration_max_before']:.1f}) → {mm['penetration_after']:.2f} "
           f"({mm['penetration_max_after']:.1f})")  # fmt: skip
    return (
        f"| {name} | {rep['frames']} | {rep['scale']:.3f} | {mm['ik_error_mean']:.1f} | "
        f"{mm['key_error_mean']:.1f} / {mm['key_error_max']:.1f} | {skate} | {pen} | {rep['limit_violations']} |{extra}"
    )


def mixamo_bvh(clip: str, folder: Path) -> tuple[Path, Path]:
    """``clip`` exported as a Mixamo-named BVH, and the map file for its wrists (End Sites)."""
    bvh = folder / f"{clip}.bvh"
    motion_export(clip, bvh, fps=30.0)
    text = bvh.read_text()
    for body, bone in MIXAMO.items():
        text = re.sub(rf"\b(ROOT|JOINT) {body}\b", rf"\1 mixamorig:{bone}", text)
    bvh.write_text(text)
    mp = folder / "map.toml"
    lines = [f'{b} = "{n}"' for b, n in MIXAMO.items()]
    mp.write_text(
        "[bodies]\n" + "\n".join([*lines, 'right_wrist = "RightForeArm_end"', 'left_wrist = "LeftForeArm_end"'])
    )
    return bvh, mp


def main() -> None:
    """Retarget every clip; print and append the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="benchmarks/RESULTS.md")
    args = ap.parse_args()
    t0, load0 = time.perf_counter(), uptime()
    a1, hum = get_character("a1"), get_character("humanoid")
    head = ("| clip | frames | scale | IK error mm (mean) | after clean-up mm (mean / max) | foot skate mm/s | "
            "penetration mm (deepest) | limit violations |")  # fmt: skip
    lines = [
        f"\n## Retargeting quality per clip (issue 17, {datetime.date.today()})\n",
        "Command: `.venv/bin/python benchmarks/retarget_quality.py`; machine: "
        f"{lscpu_model()}, 2 cores; load before: {load0}.\n",
        "Key-body error: mapped bodies against their IK targets (root, limbs' joints and feet; the targets already "
        "carry the new character's segment lengths). Clean-up: ground, pinned feet in contact phases, no "
        "penetration; a contact phase over a looping clip's wrap is one phase. Foot skate: mean horizontal speed "
        "of the feet over steps in contact at both ends. Gripping feet keep: the share of the clip's speed that a "
        "body would keep if its planted feet (below 0.1 of their height range) did not slide, as `ampkit motion "
        "info` prints it; below 0.9 the clip skates. 30 fps.\n",
        "**Laikago → Unitree A1** (built-in map: chassis, hip-pitch axes, knees, toes):\n",
        head + " gripping feet keep (Laikago → A1) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    dogs = ["laikago_walk", *dog_json.available_clips()[0]]
    for name in track(dogs, description="laikago -> a1"):
        clip = load_clip(name)
        r = retarget_clip(resample_source(source_from_clip(clip), 30.0), a1, LAIKAGO_TO_A1)
        keep = [clip_stance(c).get("implied_ratio") for c in (clip, r.clip)]
        cell = " → ".join(f"{k:.2f}" for k in keep) if None not in keep else "- (does not travel)"
        lines.append(row(name, retarget_report(r), f" {cell} |"))
    lines += [
        "",
        "**Humanoid → humanoid through a Mixamo-named BVH** (joint positions and the feet's orientations; "
        "last column: body positions against the clip itself before clean-up, mean / max over bodies and "
        "frames but the last, which the export wraps):\n",
        head + " vs clip mm |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    humans = [n for n in shipped_clips() if load_clip(n).character.name == "humanoid"]
    with tempfile.TemporaryDirectory() as tmp:
        for name in track(humans, description="humanoid via BVH"):
            bvh, mp = mixamo_bvh(name, Path(tmp))
            src = resample_source(source_from_bvh(read_bvh(bvh), "y", 0.01), 30.0)
            bm, _ = body_map(tuple(src.names), hum, mp)
            r = retarget_clip(src, hum, bm)
            ik_clip = retarget_clip(src, hum, bm, cleanup=None).clip
            p0 = export_arrays(load_clip(name), 30.0)["body_pos"]  # the clip at the same 30 fps times
            p1 = clip_poses(ik_clip)[0]
            n = min(len(p0), len(p1)) - 1
            d = 1e3 * np.linalg.norm(p1[:n] - p0[:n], axis=-1)
            lines.append(
                row(name.removeprefix("humanoid3d_"), retarget_report(r), f" {d.mean():.1f} / {d.max():.1f} |")
            )
    lines.append(f"\nWall time {time.perf_counter() - t0:.0f} s; load after: {uptime()}.")
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
