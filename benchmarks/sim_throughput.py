"""BatchSim throughput against the machine's physical limit, measured in one run on the same cores.

For each batch size N the same workload runs three times from the same initial states
(reference-state initialisation from walk/run/spinkick, then the same random PD targets):

1. ``batch``: ``BatchSim.step`` on all cores, with its state extraction (BodyState tensors),
   contact flags and blow-up checks, for ``--seconds`` of wall time in total;
2. ``raw_batch``: the same control steps through ``mujoco.batch.Batch.step`` alone (C only);
3. ``raw``: the same control steps as plain ``mujoco.mj_step(model, data, nstep)`` on one
   thread, one MjData per environment (bit-identical trajectories to 1 and 2, which is checked).

They alternate in chunks of about 0.2 s, so that other jobs' load falls on all three alike.

The physical limit is (cores used) x (the single-thread raw rate); ``ratio`` is BatchSim's
physics steps/s over it. Usage::

    .venv/bin/python benchmarks/sim_throughput.py --seconds 5 --json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import mujoco
import numpy as np
import torch
from rich.console import Console
from rich.progress import Progress

from ampkit.motion.library import MotionLibrary
from ampkit.sim import BatchSim

CLIPS = ["humanoid3d_walk", "humanoid3d_run", "humanoid3d_spinkick"]


def workload(sim: Any, steps: int, seed: int) -> np.ndarray:
    """RSI into ``sim``; returns ``[steps, N, ndof]`` PD targets: the initial pose plus noise."""
    lib = MotionLibrary(CLIPS, dtype=torch.float64)
    g = torch.Generator().manual_seed(seed)
    ids = lib.sample_clips(sim.num_envs, g)
    state = lib.sample(ids, lib.sample_times(ids, g))
    sim.set_state(state)
    rng = np.random.default_rng(seed)
    noise = rng.uniform(-0.3, 0.3, (steps, sim.num_envs, sim.num_dof))
    return state.dof_pos.numpy()[None] + noise


def measure(
    num_envs: int, seconds: float, threads: int, progress: Progress | None = None
) -> dict[str, float | int | bool]:
    """One batch size: rates in physics steps per second and the ratio to the physical limit.

    The three variants run in alternating chunks of about 0.2 s from the same state, so that
    load from other jobs on a shared machine falls on all three alike.
    """
    sim = BatchSim("humanoid", num_envs, control_hz=30, sim_hz=600, threads=threads)
    chunk = max(1, int(0.2 * 50_000 * sim.threads / (num_envs * sim.substeps)))
    cap = chunk * int(max(2, seconds * 200_000 / (num_envs * sim.substeps * chunk) + 1))
    targets = workload(sim, cap, seed=num_envs)
    ctrls = sim.map.ctrl(targets.reshape(-1, sim.num_dof)).reshape(cap, num_envs, -1)
    model = sim.model
    datas = []
    for row in sim.batch.state:
        d = mujoco.MjData(model)
        mujoco.mj_setState(model, d, row, int(mujoco.mjtState.mjSTATE_INTEGRATION))
        datas.append(d)
    ctrl = sim.batch.bind("ctrl")
    stage = int(mujoco.mjtStage.mjSTAGE_POS)
    task = progress.add_task(f"N={num_envs}", total=seconds) if progress else None
    t_batch = t_raw_batch = t_raw = 0.0
    cpu_batch = cpu_raw = 0.0
    identical = True
    k = 0
    while k + chunk <= cap and t_batch < seconds:
        s0 = sim.batch.state.copy()
        t0, c0 = time.perf_counter(), time.process_time()
        for i in range(k, k + chunk):
            sim.step(targets[i])
        t_batch += time.perf_counter() - t0
        cpu_batch += time.process_time() - c0
        s1 = sim.batch.state.copy()
        sim.batch.state[:] = s0
        t0 = time.perf_counter()
        for i in range(k, k + chunk):
            ctrl[:] = ctrls[i]
            sim.batch.step(nstep=sim.substeps, stage=stage)
        t_raw_batch += time.perf_counter() - t0
        identical &= bool(np.array_equal(sim.batch.state, s1))
        t0, c0 = time.perf_counter(), time.process_time()
        for i in range(k, k + chunk):
            for d, c in zip(datas, ctrls[i], strict=True):
                d.ctrl[:] = c
                mujoco.mj_step(model, d, nstep=sim.substeps)
        t_raw += time.perf_counter() - t0
        cpu_raw += time.process_time() - c0
        k += chunk
        if progress and task is not None:
            progress.update(task, completed=min(t_batch, seconds))
    identical &= all(np.array_equal(d.qpos, sim.batch.bind("qpos")[i]) for i, d in enumerate(datas))
    steps = k * num_envs * sim.substeps
    raw, raw_batch, batch = steps / t_raw, steps / t_raw_batch, steps / t_batch
    return {
        "num_envs": num_envs,
        "control_steps": k,
        "substeps": sim.substeps,
        "cores": sim.threads,
        "raw_steps_per_s": raw,
        "raw_batch_steps_per_s": raw_batch,
        "batch_steps_per_s": batch,
        "batch_control_steps_per_s": batch / sim.substeps,
        "ratio": batch / (sim.threads * raw),
        "raw_batch_ratio": raw_batch / (sim.threads * raw),
        "trajectories_identical": identical,
        # CPU seconds the process got per wall second while BatchSim ran (< cores on a loaded machine).
        "batch_cores_obtained": cpu_batch / t_batch,
        # Physics steps per CPU second, BatchSim over raw: its efficiency on the CPU time it got.
        "cpu_efficiency": (steps / cpu_batch) / (steps / cpu_raw),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=5.0, help="wall seconds of BatchSim stepping per batch size")
    p.add_argument("--envs", type=int, nargs="+", default=[64, 256], help="batch sizes")
    p.add_argument("--threads", type=int, default=0, help="BatchSim threads (0: all cores)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args()
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    load_before = os.getloadavg()
    console = Console(stderr=True)
    with Progress(console=console, transient=True) as progress:
        runs = [measure(n, args.seconds, args.threads, progress) for n in args.envs]
    out = {
        **{k: runs[-1][k] for k in ("raw_steps_per_s", "batch_steps_per_s", "ratio", "num_envs", "cores")},
        "runs": runs,
        "load_before": load_before,
        "load_after": os.getloadavg(),
        "model": "humanoid, 1/600 s, 30 Hz control",
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for r in runs:
        print(
            f"N={r['num_envs']:4d}: raw 1 thread {r['raw_steps_per_s']:8.0f} steps/s | Batch.step (C only) "
            f"{r['raw_batch_steps_per_s']:8.0f} | BatchSim {r['batch_steps_per_s']:8.0f} "
            f"({r['batch_control_steps_per_s']:6.0f} control steps/s) | ratio {r['ratio']:.3f} "
            f"on {r['cores']} cores ({r['batch_cores_obtained']:.2f} obtained) | per CPU second "
            f"{r['cpu_efficiency']:.3f} | identical {r['trajectories_identical']}"
        )
    print(f"load average before {load_before}, after {out['load_after']}")


if __name__ == "__main__":
    main()
