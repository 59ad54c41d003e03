"""Per-joint GRU prior: one batched computation vs a Python loop over J nn.GRU modules.

Forward + backward (sum of logits) at J=24, T=16, B=256, D=12, H=32 by default; both are timed in
the same run, on the same inputs and weights, and the ratio is printed.

    .venv/bin/python benchmarks/per_joint_prior.py [--threads 1] [--repeats 20]
"""

from __future__ import annotations

import argparse
import os
import time

import torch

from ampkit.structured.priors import LoopedPerJointPrior, PerJointGRUPrior


def time_fwd_bwd(model: torch.nn.Module, x: torch.Tensor, repeats: int) -> float:
    for _ in range(3):  # warm-up
        model(x).sum().backward()
    best = float("inf")
    for _ in range(repeats):
        model.zero_grad(set_to_none=True)
        t0 = time.perf_counter()
        model(x).sum().backward()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--joints", type=int, default=24)
    p.add_argument("--frames", type=int, default=16)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--feat", type=int, default=12)
    p.add_argument("--hidden", type=int, default=32)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=20)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.set_flush_denormal(True)
    torch.manual_seed(0)
    loop = LoopedPerJointPrior(a.joints, a.feat, a.hidden)
    batched = PerJointGRUPrior(a.joints, a.feat, a.hidden)
    batched.load_from_modules(loop.grus, loop.heads)
    x = torch.randn(a.batch, a.frames, a.joints, a.feat)
    err = (loop(x) - batched(x)).abs().max().item()
    t_loop = time_fwd_bwd(loop, x, a.repeats)
    t_batched = time_fwd_bwd(batched, x, a.repeats)
    print(f"J={a.joints} T={a.frames} B={a.batch} D={a.feat} H={a.hidden} threads={a.threads}")
    print(f"load average: {os.getloadavg()[0]:.2f}")
    print(f"max |loop - batched| logits: {err:.2e}")
    print(f"loop of {a.joints} nn.GRU   fwd+bwd: {1e3 * t_loop:8.2f} ms (best of {a.repeats})")
    print(f"batched (stacked)   fwd+bwd: {1e3 * t_batched:8.2f} ms (best of {a.repeats})")
    print(f"speed-up: {t_loop / t_batched:.2f}x")


if __name__ == "__main__":
    main()
