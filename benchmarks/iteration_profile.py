"""Where a training iteration's time goes, phase by phase (issue 14's profile).

Runs ``Trainer.train`` on an environment's own recipe for ``--iterations`` iterations with a run
directory (so periodic evaluations, checkpoints, snapshots and logging all happen as in
``ampkit train``), with a timer wrapped around each phase. Nested phases are reported inside
their parent (``env.step`` holds ``physics`` and ``features``). Periodic work (evaluation every
``eval_every``, checkpoints every ``checkpoint_every`` iterations) is amortised per iteration.

    .venv/bin/python benchmarks/iteration_profile.py --iterations 50 --out benchmarks/RESULTS.md
"""

from __future__ import annotations

import argparse
import datetime
import functools
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

import ampkit.envs.character_env as character_env
import ampkit.train.trainer as trainer_mod
from ampkit.train.logging import RunLogger
from ampkit.train.recipes import make_config
from machine import append_section, lscpu_model, uptime  # benchmarks/machine.py (the script's directory)

SPENT: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)
IN_TRAINING_STEP = [False]  # features are counted only inside the training env's step, not in evaluations


def timed(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` with its wall time added to ``SPENT[name]``."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            SPENT[name] += time.perf_counter() - t0
            CALLS[name] += 1

    return wrapper


#: (phase, parent phase or "", what it covers)
PHASES = (
    ("collect", "", "the rollout: rollout_steps control steps of every environment"),
    ("env.step", "collect", "CharacterEnv.step: PD targets, physics, features, task reward, resets"),
    ("physics", "env.step", "BatchSim.step: MuJoCo substeps of all environments (2 threads)"),
    ("features", "env.step", "amp_features of the new states (and of reset states)"),
    ("policy.act", "collect", "actor forward pass and sampling"),
    ("policy.value", "collect", "critic on the terminal observations"),
    ("storage.add", "collect", "writing the transition into the rollout storage"),
    ("update_discriminator", "", "discriminator normaliser update and steps (reference sampling included)"),
    ("reference_windows", "-", "env.sample_reference_amp_obs (in the discriminator update and the batch distance)"),
    ("compute_rewards", "", "style reward of every window and the reward mix"),
    ("gae", "", "generalised advantage estimation"),
    ("ppo_update", "", "PPO epochs and minibatches"),
    ("obs_norm.update", "", "running observation normaliser"),
    ("train/style_distance", "", "Fréchet distance on the training batch (per iteration)"),
    ("periodic_eval", "", "deterministic evaluation episodes (every eval_every iterations)"),
    ("save", "", "checkpoint and snapshot writing (every checkpoint_every iterations)"),
    ("log", "", "metrics.jsonl, TensorBoard and the progress line"),
    ("plot", "", "learning_curves.png at the end of training"),
)


def instrument(tr: trainer_mod.Trainer) -> None:
    """Wrap the trainer's, environment's and modules' phase functions with timers."""
    env: Any = tr.env
    tr.collect = timed("collect", tr.collect)  # type: ignore[method-assign]
    step = timed("env.step", env.step)

    def flagged_step(actions: torch.Tensor) -> Any:
        IN_TRAINING_STEP[0] = True
        try:
            return step(actions)
        finally:
            IN_TRAINING_STEP[0] = False

    env.step = flagged_step
    env.sim.step = timed("physics", env.sim.step)
    features, timed_features = character_env.amp_features, timed("features", character_env.amp_features)
    character_env.amp_features = lambda *a, **k: (timed_features if IN_TRAINING_STEP[0] else features)(*a, **k)
    env.sample_reference_amp_obs = timed("reference_windows", env.sample_reference_amp_obs)
    tr.policy.act = timed("policy.act", tr.policy.act)  # type: ignore[method-assign]
    tr.policy.value = timed("policy.value", tr.policy.value)  # type: ignore[method-assign]
    tr.storage.add = timed("storage.add", tr.storage.add)  # type: ignore[method-assign]
    tr.update_discriminator = timed("update_discriminator", tr.update_discriminator)  # type: ignore[method-assign]
    tr.compute_rewards = timed("compute_rewards", tr.compute_rewards)  # type: ignore[method-assign]
    trainer_mod.compute_gae = timed("gae", trainer_mod.compute_gae)  # type: ignore[assignment]
    trainer_mod.ppo_update = timed("ppo_update", trainer_mod.ppo_update)  # type: ignore[assignment]
    tr.policy.obs_norm.update = timed("obs_norm.update", tr.policy.obs_norm.update)  # type: ignore[method-assign]
    trainer_mod.style_distance = timed("train/style_distance", trainer_mod.style_distance)  # type: ignore[assignment]
    tr.periodic_eval = timed("periodic_eval", tr.periodic_eval)  # type: ignore[method-assign]
    tr.save = timed("save", tr.save)  # type: ignore[method-assign]
    RunLogger.log = timed("log", RunLogger.log)  # type: ignore[method-assign]
    tr._plot_curves = timed("plot", tr._plot_curves)  # type: ignore[method-assign]


def main() -> None:
    """Profile, print the table and append it to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="humanoid-imitate")
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--out", default="benchmarks/RESULTS.md")
    args = ap.parse_args()
    probe = make_config(args.env)
    cfg = make_config(args.env, steps=args.iterations * probe.steps_per_iteration, seed=0)
    torch.set_num_threads(cfg.threads)
    load_before = uptime()
    with tempfile.TemporaryDirectory() as d:
        tr = trainer_mod.Trainer(cfg, Path(d) / "run")
        instrument(tr)
        t0 = time.perf_counter()
        tr.train(progress=False)
        wall = time.perf_counter() - t0
        ckpt_mb = (Path(d) / "run" / "checkpoint.pt").stat().st_size / 1e6
    n = tr.iteration
    load = uptime()
    cpu = lscpu_model()
    top = sum(SPENT[p] for p, parent, _ in PHASES if not parent)  # "-": counted inside other phases already
    lines = [
        f"\n## Where a training iteration's time goes ({args.env}, {datetime.date.today()})\n",
        f"Command: `.venv/bin/python benchmarks/iteration_profile.py --env {args.env} --iterations "
        f"{args.iterations}`  ",
        f"Machine: {cpu}, 2 cores; `uptime` before: {load_before}; after: {load}  ",
        f"Config: the env's recipe (num_envs {cfg.num_envs}, rollout {cfg.rollout_steps}, actor/critic "
        f"{cfg.ppo.actor_hidden}, disc {cfg.amp.hidden}, eval every {cfg.eval_every}, checkpoint every "
        f"{cfg.checkpoint_every}, torch threads {cfg.threads}). {n} iterations, {tr.steps} env steps in "
        f"{wall:.1f} s: **{tr.steps / wall:.0f} env-steps/s** including everything below; checkpoint "
        f"{ckpt_mb:.1f} MB.\n",
        "| phase | inside | ms per iteration | share of the iteration | calls per iteration | what |",
        "|---|---|---:|---:|---:|---|",
    ]
    for phase, parent, what in PHASES:
        ms = 1e3 * SPENT[phase] / n
        lines.append(f"| {phase} | {parent or ''} | {ms:.1f} | {SPENT[phase] / wall:.1%} | "
                     f"{CALLS[phase] / n:.2f} | {what} |")  # fmt: skip
    lines.append(f"| (not in any phase) | - | {1e3 * (wall - top) / n:.1f} | {(wall - top) / wall:.1%} | | "
                 "loop overhead, episode statistics, curriculum, run info and logger setup |")  # fmt: skip
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
