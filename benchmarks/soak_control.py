"""The soak run's control: is a slowdown over the hour the process ageing, or the policy learning?

In one new process, a trainer resumed from the soak run's last checkpoint (the trained policy, its
replay buffers and environments) and a fresh trainer of the same config take iterations in turn.
If the resumed one runs at the soak's end rate and the fresh one at its start rate, the slowdown
belongs to the states the trained policy reaches, not to the age of the process.

    .venv/bin/python benchmarks/soak_control.py --run-dir runs/soak --iterations 15
"""

from __future__ import annotations

import argparse
import json
import time

from ampkit.train.trainer import Trainer
from machine import uptime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-dir", default="runs/soak")
    ap.add_argument("--iterations", type=int, default=15)
    args = ap.parse_args()
    load0 = uptime()
    resumed = Trainer.resume(args.run_dir)
    fresh = Trainer(resumed.cfg)
    times: dict[str, list[float]] = {"resumed": [], "fresh": []}
    for tr in (resumed, fresh):
        tr.iterate()  # warm-up, not timed
    for _ in range(args.iterations):
        for name, tr in (("resumed", resumed), ("fresh", fresh)):
            t0 = time.perf_counter()
            tr.iterate()
            times[name].append(time.perf_counter() - t0)
    steps = resumed.cfg.steps_per_iteration
    out = {k: steps * len(v) / sum(v) for k, v in times.items()}
    out.update(load_before=load0, load_after=uptime(), resumed_at_steps=resumed.steps)  # type: ignore[arg-type]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
