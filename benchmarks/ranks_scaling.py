"""1 process against K torch.distributed ranks (issue 19): env-steps/s and fraction of the physics limit, one run.

Each variant is ``ampkit train`` on ``humanoid-imitate`` from scratch for ``--seconds`` of wall
time (then Ctrl-C: it checkpoints and stops). One process gets all the cores' physics threads;
K ranks get one physics thread each (``env_config.threads=1``), ``num_envs`` each. The rate is
the steps all ranks made between rank 0's log lines (watched as they are written) from the end of
the first fifth of the run to its last, periodic evaluations and checkpoints included. The physics limit (cores x the
single-thread control rate on RSI states, ``benchmarks/physics_limit.py``) is measured before
and after; variants alternate ``--repeats`` times so that drift falls on all alike.

    .venv/bin/python benchmarks/ranks_scaling.py --ranks 1 2 --seconds 180 --repeats 2
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import lscpu_model, uptime
from physics_limit import mean_limit, physics_limit


def run_variant(ranks: int, seconds: float, num_envs: int, root: Path) -> dict[str, float]:
    """Train for ``seconds`` on ``ranks`` ranks; env-steps/s between the first and the last logged iteration."""
    run = root / f"r{ranks}"
    shutil.rmtree(run, ignore_errors=True)
    threads = (os.cpu_count() or 1) if ranks == 1 else 1
    args = ["train", "--env", "humanoid-imitate", "--run-dir", str(run), "--no-progress", "--steps", str(10**9),
            "--set", f"num_envs={num_envs}", "--set", f"env_config.threads={threads}"]  # fmt: skip
    launch = (
        ["-m", "ampkit", *args]
        if ranks == 1
        else ["-m", "torch.distributed.run", "--standalone", f"--nproc-per-node={ranks}", "-m", "ampkit", *args]
    )
    proc = subprocess.Popen([sys.executable, *launch], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True, env={**os.environ, "OMP_NUM_THREADS": "1"})  # fmt: skip
    seen: list[tuple[float, int]] = []  # (wall time, steps) each time rank 0 logs an iteration
    t0 = time.perf_counter()
    metrics = run / "metrics.jsonl"
    while time.perf_counter() - t0 < seconds:
        time.sleep(0.25)
        if metrics.exists():
            lines = metrics.read_text().splitlines()
            if lines and (not seen or len(lines) > seen[-1][1]):
                seen.append((time.perf_counter(), len(lines)))
    os.killpg(proc.pid, signal.SIGINT)  # every rank checkpoints and stops
    _, err = proc.communicate(timeout=300)
    steps = [json.loads(line)["step"] for line in metrics.read_text().splitlines()]
    start = seen[len(seen) // 5]  # the first fifth is start-up (imports, model compile, the first short episodes)
    (t_a, n_a), (t_b, n_b) = start, seen[-1]
    return {"ranks": ranks, "env_steps": steps[-1], "iterations": len(steps),
            "env_steps_per_s": (steps[n_b - 1] - steps[n_a - 1]) / (t_b - t_a)}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seconds", type=float, default=180.0)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--num-envs", type=int, default=256, help="environments per rank")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    load0 = uptime()
    cores = os.cpu_count() or 1
    lim = [physics_limit()]
    rows: dict[int, list[dict[str, float]]] = {k: [] for k in args.ranks}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeats):
            for k in args.ranks:
                r = run_variant(k, args.seconds, args.num_envs, Path(tmp))
                rows[k].append(r)
                print(f"repeat {rep} ranks {k}: {r['env_steps_per_s']:.0f} env-steps/s", file=sys.stderr, flush=True)
    lim.append(physics_limit())
    limit = mean_limit(lim).rsi.control_steps_per_s * cores
    out = {"date": datetime.datetime.now(datetime.UTC).isoformat(timespec="minutes"), "cpu": lscpu_model(),
           "cores": cores, "load_before": load0, "load_after": uptime(), "limit_steps_per_s": limit,
           "num_envs_per_rank": args.num_envs, "seconds": args.seconds, "variants": {}}  # fmt: skip
    base = None
    for k, rs in rows.items():
        rate = sum(r["env_steps_per_s"] for r in rs) / len(rs)
        base = base or rate
        out["variants"][k] = {"env_steps_per_s": rate, "fraction_of_limit": rate / limit,
                              "speedup_vs_first": rate / base, "runs": rs}  # fmt: skip
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"physics limit {limit:.0f} env-steps/s ({cores} cores); {out['load_before']} -> {out['load_after']}")
        for k, v in out["variants"].items():
            print(
                f"ranks {k}: {v['env_steps_per_s']:.0f} env-steps/s ({v['fraction_of_limit']:.2f} of the limit, "
                f"{v['speedup_vs_first']:.2f}x)"
            )


if __name__ == "__main__":
    main()
