"""Throughput of MotionLibrary.sample: body states (with FK) per second for a large batch.

Usage: python benchmarks/motion_sampling.py [--n 100000] [--repeats 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from ampkit.motion.clip import shipped_clips
from ampkit.motion.library import MotionLibrary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=100_000, help="states per sample call")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls (best is reported)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    torch.set_flush_denormal(True)
    lib = MotionLibrary([n for n in shipped_clips() if n.startswith("humanoid3d")])
    ids = lib.sample_clips(args.n)
    times = lib.sample_times(ids)
    lib.sample(ids[:16], times[:16])  # warm-up
    best = float("inf")
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        lib.sample(ids, times)
        best = min(best, time.perf_counter() - t0)
    out = {
        "n": args.n,
        "clips": lib.num_clips,
        "threads": torch.get_num_threads(),
        "seconds": round(best, 4),
        "states_per_s": round(args.n / best),
    }
    print(json.dumps(out) if args.json else f"{args.n} states in {best:.3f} s ({out['states_per_s']:,} states/s)")


if __name__ == "__main__":
    main()
