"""What ``BatchSim(readouts=True)`` costs: control steps/s with and without the safety read-outs.

Two simulators of the same N humanoids start from the same reference states and get the same
random PD targets; one is built with ``readouts=True`` (foot force sensors, a velocity stage
after each step, four more bound arrays, and :class:`ampkit.sim.SimReadouts` gathered into
tensors every step). They alternate in chunks of ``--chunk`` control steps so that other jobs'
load falls on both alike. ``--level env`` compares ``CharacterEnv.step`` (humanoid-heading) without
and with ``CharacterEnvConfig.safety`` instead, which adds the five penalty kernels. Usage::

    .venv/bin/python benchmarks/sim_readouts.py --num-envs 256 --seconds 20 --json [--level env]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import numpy as np
import torch

from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
from ampkit.envs.safety import SafetyRewardConfig
from ampkit.envs.tasks import TaskConfig
from ampkit.motion.library import MotionLibrary
from ampkit.sim import BatchSim


def _start(sim: BatchSim, seed: int) -> np.ndarray:
    lib = MotionLibrary(["humanoid3d_walk", "humanoid3d_run"], dtype=torch.float64)
    g = torch.Generator().manual_seed(seed)
    ids = lib.sample_clips(sim.num_envs, g)
    state = lib.sample(ids, lib.sample_times(ids, g))
    sim.set_state(state)
    return state.dof_pos.numpy()


def main() -> None:
    """Run the comparison and print control steps/s of both and the slowdown."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--seconds", type=float, default=20.0, help="wall time over both variants")
    ap.add_argument("--chunk", type=int, default=10, help="control steps per alternation")
    ap.add_argument("--threads", type=int, default=0, help="stepping threads (0: all cores)")
    ap.add_argument("--level", choices=("sim", "env"), default="sim", help="BatchSim.step or CharacterEnv.step")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    sims: dict[bool, Any] = {}
    if args.level == "sim":
        sims = {k: BatchSim("humanoid", args.num_envs, threads=args.threads, readouts=k) for k in (False, True)}
        base = {k: _start(s, 0) for k, s in sims.items()}
    else:
        safety = SafetyRewardConfig(torque=1e-5, action_rate=0.01, foot_impact=1e-3, stumble=0.5, foot_clearance=1.0)
        for k in (False, True):
            task = TaskConfig(name="heading")
            cfg = CharacterEnvConfig(threads=args.threads, task=task, safety=safety if k else None)
            sims[k] = CharacterEnv(args.num_envs, 0, cfg)
            sims[k].reset()
        base = {k: np.zeros((args.num_envs, sims[k].action_dim)) for k in sims}
    rng = np.random.default_rng(0)
    elapsed = {False: 0.0, True: 0.0}
    steps = {False: 0, True: 0}
    t_end = time.perf_counter() + args.seconds
    while time.perf_counter() < t_end:
        noise = rng.uniform(-0.3, 0.3, (args.chunk, args.num_envs, base[False].shape[1]))
        for k, sim in sims.items():
            t0 = time.perf_counter()
            for t in range(args.chunk):
                a = base[k] + noise[t]
                sim.step(a if args.level == "sim" else torch.from_numpy(a).float())
            elapsed[k] += time.perf_counter() - t0
            steps[k] += args.chunk
    rate = {k: steps[k] * args.num_envs / elapsed[k] for k in sims}
    out = {
        "level": args.level,
        "num_envs": args.num_envs,
        "threads": args.threads or os.cpu_count(),
        "control_steps": steps[False],
        "env_steps_per_s_off": round(rate[False]),
        "env_steps_per_s_readouts": round(rate[True]),
        "slowdown": round(1.0 - rate[True] / rate[False], 4),
        "load_average": os.getloadavg(),
    }
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:>26}: {v}")


if __name__ == "__main__":
    main()
