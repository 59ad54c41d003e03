"""MuJoCo Warp (WarpSim) worlds per second against BatchSim on this machine's cores, in one run.

For each number of worlds N, the same workload as ``sim_throughput.py`` (reference-state initialisation
from walk/run/spinkick, then PD targets = the initial pose plus uniform noise of 0.3 rad) runs through
``WarpSim.step`` for ``--steps`` control steps after ``--warmup`` untimed ones (the first compiles the
kernels and records the CUDA graph), with a device synchronisation before each clock reading. With
``--cpu-baseline`` the same steps run on ``BatchSim`` (``position3`` servos like Warp, all cores), so the
ratio compares the two backends on the same machine at the same moment. Reported: env steps (control
steps x worlds) per second and physics steps per second (x substeps). Usage::

    .venv/bin/python benchmarks/warp_throughput.py --device cuda --worlds 1024 4096 16384 --cpu-baseline
    .venv/bin/python benchmarks/warp_throughput.py --device cpu --worlds 16 64 --steps 10   # no GPU
"""

from __future__ import annotations

import argparse
import datetime
import time
from typing import Any

import numpy as np
import torch
from rich.progress import Progress

from ampkit.characters.mjcf import MJCFConfig
from ampkit.sim import BatchSim
from ampkit.sim.warp_sim import WarpSim, import_warp
from machine import append_section, lscpu_model, uptime  # benchmarks/machine.py (the script's directory)
from sim_throughput import workload  # the same RSI states and PD targets as the BatchSim benchmark


def time_steps(sim: Any, targets: np.ndarray, warmup: int, sync: Any) -> tuple[float, int]:
    """Seconds for the control steps after the first ``warmup`` of ``targets``, and the blow-ups seen."""
    tgt = torch.as_tensor(targets, dtype=torch.float64)
    if isinstance(sim, WarpSim):
        tgt = tgt.to(sim.device)
    failed = 0
    for i in range(warmup):
        sim.step(tgt[i])
    sync()
    t0 = time.perf_counter()
    for i in range(warmup, len(tgt)):
        failed += int(sim.step(tgt[i]).failed.sum())
    sync()
    return time.perf_counter() - t0, failed


def measure(n: int, device: str, steps: int, warmup: int, cpu_baseline: bool) -> dict[str, Any]:
    """One number of worlds: WarpSim's rates and, with ``cpu_baseline``, BatchSim's on the same workload."""
    wp, _ = import_warp()
    sim = WarpSim("humanoid", n, 30, 600, device=device)
    targets = workload(sim, warmup + steps, seed=n)  # sets the RSI states, returns the targets
    seconds, failed = time_steps(sim, targets, warmup, lambda: wp.synchronize_device(sim.wp_device))
    row: dict[str, Any] = {"worlds": n, "substeps": sim.substeps, "warp_s": seconds, "warp_failed": failed}
    row["warp_env_steps_per_s"] = n * steps / seconds
    row["warp_physics_steps_per_s"] = row["warp_env_steps_per_s"] * sim.substeps
    if cpu_baseline:
        cpu = BatchSim("humanoid", n, 30, 600, threads=0, mjcf=MJCFConfig(ball_actuator="position3"))
        workload(cpu, warmup + steps, seed=n)  # the same states (same seed); the same targets
        cpu_s, cpu_failed = time_steps(cpu, targets, warmup, lambda: None)
        row.update(cpu_s=cpu_s, cpu_failed=cpu_failed, cpu_threads=cpu.threads)
        row["cpu_env_steps_per_s"] = n * steps / cpu_s
        row["warp_over_cpu"] = row["warp_env_steps_per_s"] / row["cpu_env_steps_per_s"]
    return row


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cuda", help="Warp device: cuda, cuda:N, or cpu (slow; for a check)")
    p.add_argument("--worlds", type=int, nargs="+", default=[1024, 2048, 4096, 8192, 16384], help="numbers of worlds")
    p.add_argument("--steps", type=int, default=60, help="timed control steps per number of worlds (30 Hz)")
    p.add_argument("--warmup", type=int, default=3, help="untimed control steps first (kernel compile, graph)")
    p.add_argument("--cpu-baseline", action="store_true", help="also time BatchSim on all cores, same workload")
    p.add_argument("--out", default=None, help="append a markdown section to this results file")
    args = p.parse_args()
    torch.set_num_threads(1)
    wp, mjw = import_warp()
    load_before, rows = uptime(), []
    with Progress(transient=True) as progress:
        task = progress.add_task("worlds", total=len(args.worlds))
        for n in args.worlds:
            rows.append(measure(n, args.device, args.steps, args.warmup, args.cpu_baseline))
            progress.advance(task)
    dev = wp.get_device(args.device)
    cmd = "benchmarks/warp_throughput.py " + " ".join(
        [f"--device {args.device}", "--worlds " + " ".join(map(str, args.worlds)), f"--steps {args.steps}"]
        + (["--cpu-baseline"] if args.cpu_baseline else [])
    )
    lines = [
        f"## MuJoCo Warp worlds per second (issue 19, {datetime.date.today()})",
        "",
        f"`{cmd}`: humanoid, 600 Hz physics, 30 Hz control, position3 ball servos on both backends, "
        f"{args.steps} timed control steps after {args.warmup} untimed. Warp device {dev.name} ({dev.alias}); "
        f"mujoco-warp {getattr(mjw, '__version__', '?')}, warp-lang {wp.__version__}; CPU {lscpu_model()}; "
        f"load before: {load_before}; after: {uptime()}.",
        "",
        "| worlds | Warp env steps/s | Warp physics steps/s | blow-ups | BatchSim env steps/s (threads) | Warp / BatchSim |",  # noqa: E501
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        cpu = f"{r['cpu_env_steps_per_s']:,.0f} ({r['cpu_threads']})" if "cpu_s" in r else "-"
        ratio = f"{r['warp_over_cpu']:.3g}" if "cpu_s" in r else "-"
        lines.append(
            f"| {r['worlds']} | {r['warp_env_steps_per_s']:,.0f} | {r['warp_physics_steps_per_s']:,.0f} | "
            f"{r['warp_failed']} | {cpu} | {ratio} |"
        )
    append_section(lines + [""], args.out)


if __name__ == "__main__":
    main()
