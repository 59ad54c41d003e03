"""Soak run (issue 18): train the default humanoid walk for an hour; memory, open files and speed every minute.

Everything a real run does happens: periodic evaluations, checkpoints and snapshots, the log and
TensorBoard. A sampler thread records, once a minute, the process's resident memory (VmRSS),
its open file descriptors (``/proc/self/fd``), its threads, and the env-steps/s over the minute.
Growth is measured after a warm-up: the mean of the last 10 samples against the mean of the
10 samples after ``--warmup`` minutes. Writes a JSON file and a plot; prints a summary.

    .venv/bin/python benchmarks/soak.py --minutes 60 --out benchmarks/figures/soak
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import signal
import threading
import time
from pathlib import Path

from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer
from machine import lscpu_model, uptime


def rss_mib() -> float:
    """This process's resident memory in MiB (``VmRSS`` of ``/proc/self/status``)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def growth(values: list[float], start: int, n: int = 10) -> float:
    """Relative growth: the mean of the last ``n`` values against the mean of ``n`` values from ``start``."""
    base = values[start : start + n]
    end = values[-n:]
    return (sum(end) / len(end)) / (sum(base) / len(base)) - 1.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--interval", type=float, default=60.0, help="seconds between samples")
    ap.add_argument("--warmup", type=int, default=5, help="samples left out before the growth baseline")
    ap.add_argument("--run-dir", default="runs/soak")
    ap.add_argument("--out", default="benchmarks/figures/soak")
    args = ap.parse_args()

    load_before = uptime()
    cfg = make_config("humanoid-imitate", seed=0, total_steps=10**9)
    trainer = Trainer(cfg, args.run_dir)
    samples: list[dict[str, float]] = []
    t0 = time.perf_counter()
    done = threading.Event()

    def sample() -> None:
        # env-steps/s over each interval from the moments iterations ended (polled every 0.25 s), so that
        # the count of whole iterations in an interval does not quantise the rate
        changes = [(time.perf_counter(), trainer.steps)]
        next_t = t0 + args.interval
        while not done.wait(0.25):
            t, steps = time.perf_counter(), trainer.steps
            if steps != changes[-1][1]:
                changes.append((t, steps))
            if t < next_t:
                continue
            next_t += args.interval
            (ta, sa), (tb, sb) = changes[0], changes[-1]
            row = {
                "minute": (t - t0) / 60.0,
                "rss_mib": rss_mib(),
                "open_files": float(len(os.listdir("/proc/self/fd"))),
                "threads": float(threading.active_count()),
                "os_threads": float(len(os.listdir("/proc/self/task"))),
                "env_steps": float(steps),
                "env_steps_per_s": (sb - sa) / (tb - ta) if tb > ta else float("nan"),
                "load_1min": os.getloadavg()[0],
            }
            samples.append(row)
            changes = changes[-1:]
            print(" ".join(f"{k}={v:.1f}" for k, v in row.items()), flush=True)
            if row["minute"] >= args.minutes:
                os.kill(os.getpid(), signal.SIGINT)  # the trainer finishes its iteration, checkpoints and returns

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    trainer.train(progress=False)
    done.set()
    sampler.join()
    load_after = uptime()

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    w = min(args.warmup, max(0, len(samples) - 20))
    summary = {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="minutes"),
        "cpu": lscpu_model(),
        "load_before": load_before,
        "load_after": load_after,
        "minutes": samples[-1]["minute"] if samples else 0.0,
        "env_steps": trainer.steps,
        "warmup_samples": w,
        **{f"growth_{k}": growth([s[k] for s in samples], w) for k in ("rss_mib", "open_files", "env_steps_per_s")},
    }
    out.with_suffix(".json").write_text(json.dumps({"summary": summary, "samples": samples}, indent=1) + "\n")
    plot(samples, w, out.with_suffix(".png"))
    print(json.dumps(summary, indent=1))


def plot(samples: list[dict[str, float]], warmup: int, path: Path) -> None:
    """Three panels over minutes: resident memory, open files, env-steps/s; the warm-up shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    minutes = [s["minute"] for s in samples]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, key, label in zip(axes, ("rss_mib", "open_files", "env_steps_per_s"),
                              ("resident memory (MiB)", "open files", "env-steps/s"), strict=True):  # fmt: skip
        vals = [s[key] for s in samples]
        ax.plot(minutes, vals, marker=".")
        ax.set_ylabel(label)
        ax.set_ylim(0, max(vals) * 1.15 if vals else 1)
        if warmup and len(minutes) > warmup:
            ax.axvspan(0, minutes[warmup], color="0.9")
    axes[-1].set_xlabel("minutes of training (shaded: warm-up)")
    fig.suptitle("soak run: humanoid-imitate walk, default config")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


if __name__ == "__main__":
    main()
