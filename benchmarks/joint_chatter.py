"""Joint chatter of the humanoid's PD servos: simulated joint speeds against the clip's, by armature and rate.

64 walk states at random clip times (reference-state initialisation) are stepped for 8 control
steps (30 Hz) toward the clip's next poses. Per joint the rms joint speed (rad/s) is compared
with the clip's at the same times, and the root-relative body position error is reported too.
A servo that chatters shows speeds many times the clip's; a discriminator separates those
windows from the reference at once. Also replays walk, run and spin-kick with the root driven
(the tracking check of ``tests/integration/test_tracking.py``). Usage::

    .venv/bin/python benchmarks/joint_chatter.py --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

from ampkit.characters.mjcf import MJCFConfig
from ampkit.motion.library import MotionLibrary
from ampkit.sim import BatchSim

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "integration"))
from test_tracking import CLIPS, _track, replay_from_rsi  # noqa: E402  (the replays, one implementation each)

# The humanoid's DoFs of each right-side joint (chest 0-2, then neck, right hip, knee, ankle, shoulder, elbow).
JOINTS = {"neck": slice(3, 6), "hip": slice(6, 9), "knee": slice(9, 10), "ankle": slice(10, 13),
          "shoulder": slice(13, 16), "elbow": slice(16, 17)}  # fmt: skip


def rms(x: np.ndarray) -> float:
    """Root mean square of ``x``."""
    return float(np.sqrt(np.mean(x**2)))


def chatter(armature: float, sim_hz: float) -> tuple[dict[str, tuple[float, float]], float]:
    """``({joint: (sim rms, clip rms)}, mean body position error in m)`` of :func:`replay_from_rsi`."""
    sim_rms, ref_rms, err = replay_from_rsi(armature, sim_hz)
    return {k: (rms(sim_rms[s]), rms(ref_rms[s])) for k, s in JOINTS.items()}, err


def main() -> None:
    """Print the table and append it to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="markdown file to append the section to")
    args = ap.parse_args()
    torch.set_num_threads(1)
    lines = [
        f"\n## Joint chatter of the PD servos ({datetime.date.today()})\n",
        "Command: `.venv/bin/python benchmarks/joint_chatter.py`  ",
        f"Machine: 2-core CPU; `uptime`: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}\n",
        "Walk from 64 RSI states toward the clip's next poses, 8 control steps: rms joint speed, simulated / clip "
        "(rad/s, right side), the body position error, and the root-driven tracking error "
        "of walk / run / spin-kick (cm).\n",
        "| armature (kg m^2) | physics Hz | " + " | ".join(JOINTS) + " | body error (cm) | tracking (cm) |",
        "|---:|---:|" + "---:|" * len(JOINTS) + "---:|---:|",
    ]
    for arm in (0.0, 0.003, 0.01, 0.03):
        for hz in (300.0, 600.0, 1200.0):
            rms, err = chatter(arm, hz)
            sim = BatchSim("humanoid", len(CLIPS), 30, hz, 1, mjcf=MJCFConfig(armature=arm), dtype=torch.float64)
            track = _track(sim, MotionLibrary(CLIPS, dtype=torch.float64), 2.0).mean(axis=0) * 100
            cells = " | ".join(f"{a:.2f} / {b:.2f}" for a, b in rms.values())
            row = f"| {arm:g} | {hz:.0f} | {cells} | {100 * err:.1f} | " + " / ".join(f"{x:.1f}" for x in track) + " |"
            print(row, flush=True)
            lines.append(row)
    text = "\n".join(lines) + "\n"
    if args.out:
        with open(args.out, "a") as f:
            f.write(text)


if __name__ == "__main__":
    main()
