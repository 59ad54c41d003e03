"""AMP vs task-only PPO on toy-style: wall time, trainer throughput and the evaluation metrics, per seed.

Run: .venv/bin/python benchmarks/train_toy.py [--seeds 0 1 2]
"""

import argparse
import time

import torch

from ampkit.envs import get_env
from ampkit.train.recipes import make_config
from ampkit.train.rollout import evaluate_policy
from ampkit.train.trainer import Trainer


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print("| seed | run | wall s | env steps/s | style distance | task return | episode length |")
    print("|---|---|---|---|---|---|---|")
    for seed in args.seeds:
        for enabled in (True, False):
            cfg = make_config("toy-style", seed=seed, threads=args.threads, **{"amp.enabled": enabled})
            t0 = time.perf_counter()
            trainer = Trainer(cfg)
            trainer.train(progress=False)
            wall = time.perf_counter() - t0
            ev = evaluate_policy(trainer.policy, get_env("toy-style").make(64, 999))
            name = "AMP" if enabled else "task-only"
            print(
                f"| {seed} | {name} | {wall:.1f} | {trainer.steps / wall:.0f} | {ev['style_distance']:.1f} | "
                f"{ev['task_return']:.1f} | {ev['episode_length']:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
