"""Where a training iteration's time goes, phase by phase, and the trainer against the physics limit (issue 14).

For each of ``--variants`` (overrides on the recipe, :data:`trainer_speed.VARIANTS`; "before and
after"), runs ``Trainer.train`` on ``--env``'s recipe for ``--iterations`` iterations with a run
directory (so periodic evaluations, checkpoints, snapshots and logging all happen as in ``ampkit
train``), with a timer wrapped around each phase. Nested phases are reported inside their parent
(``env.step`` holds ``physics`` and ``features``). Periodic work (evaluation every ``eval_every``,
checkpoints every ``checkpoint_every`` iterations) is amortised per iteration. With
``overlap_rollout`` the rollout runs in a second thread beside the updates, so the phases' shares of
the wall time add up to more than 100%; ``collect`` is then the main thread's wait for it. With
``overlap_discriminator`` the discriminator's update runs beside the next rollout: its wall time overlaps
``collect``'s, and its CPU column holds the rollout's threads too.

The physics limit is measured before the first variant and after the last, on the states the run
simulates (:func:`physics_limit.physics_limit`: RSI states of its clips, one thread, times the cores),
once per physics setting among the variants (a ``sim_hz=300`` variant against its own 300 Hz limit);
the trainer's wall-clock env-steps/s (everything included) is reported as a fraction of it.

Each phase also gets the process's CPU time over it (every thread), and the run's total CPU time sets a
ceiling on the fraction of the limit that no overlap of phases can pass (:func:`core_ceiling`).

    .venv/bin/python benchmarks/trainer_profile.py --iterations 50 --variants recipe rollout
    .venv/bin/python benchmarks/trainer_profile.py --iterations 20 --json   # env_steps_per_s, limit_steps_per_s,
                                                                          # fraction_of_limit (of the last variant)
"""

from __future__ import annotations

import argparse
import datetime
import functools
import json
import os
import tempfile
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any
from unittest import mock

import torch

import ampkit.envs.character_env as character_env
import ampkit.eval.plots as plots_mod
import ampkit.train.collector as collector_mod
import ampkit.train.trainer as trainer_mod
from ampkit.rl.storage import RolloutStorage
from ampkit.train.logging import RunLogger
from ampkit.train.recipes import make_config
from machine import append_section, lscpu_model, uptime  # benchmarks/machine.py (the script's directory)
from physics_limit import env_clips, limit_line, mean_limit, physics_limit
from trainer_speed import VARIANTS

SPENT: dict[str, float] = defaultdict(float)
CPU: dict[str, float] = defaultdict(float)
"""Process CPU seconds (every thread of the process: physics threads, torch threads) per phase."""
CALLS: dict[str, int] = defaultdict(int)
IN_TRAINING_STEP = [False]  # features are counted only inside the training env's step, not in evaluations
INSIDE = threading.local()  # per thread: .rollout (inside collect_rollout), .act (inside policy.act)


def timed(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` with its wall time added to ``SPENT[name]`` and the process's CPU time over it to ``CPU[name]``.

    The CPU time counts every thread of the process while ``fn`` runs, so with a second thread busy beside
    it (``overlap_rollout``) it holds that thread's work too.
    """

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            SPENT[name] += time.perf_counter() - t0
            CPU[name] += time.process_time() - c0
            CALLS[name] += 1

    return wrapper


def inside(flag: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` with ``INSIDE.<flag>`` set in the calling thread while it runs."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        before = getattr(INSIDE, flag, False)
        setattr(INSIDE, flag, True)
        try:
            return fn(*args, **kwargs)
        finally:
            setattr(INSIDE, flag, before)

    return wrapper


def timed_if(when: Callable[[], bool], name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn``, timed as ``name`` (:func:`timed`) only in calls where ``when()`` holds."""
    clocked = timed(name, fn)
    return functools.wraps(fn)(lambda *a, **k: (clocked if when() else fn)(*a, **k))


#: (phase, parent phase or "", what it covers)
PHASES = (
    ("collect", "", "Trainer.collect: the rollout, or (overlap_rollout) the wait for the one in the background"),
    ("collect_rollout", "-", "the rollout's own time, in whichever thread ran it"),
    ("env.step", "collect", "CharacterEnv.step: PD targets, physics, features, task reward, resets"),
    ("physics", "env.step", "BatchSim.step: MuJoCo substeps of all environments (env_config.threads; 0: every core)"),
    ("features", "env.step", "amp_features of the new states (and of reset states)"),
    ("policy.act", "collect", "the rollout's actor and critic forward passes and sampling"),
    ("policy.value", "collect", "the rollout's critic on terminal observations (not act's own, nor PPO's)"),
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


def instrument(tr: trainer_mod.Trainer, stack: ExitStack) -> None:
    """Wrap the trainer's, environment's and modules' phase functions with timers (undone when ``stack`` closes)."""
    env: Any = tr.env

    def patch(owner: Any, attr: str, name: str) -> None:
        stack.enter_context(mock.patch.object(owner, attr, timed(name, getattr(owner, attr))))

    patch(tr, "collect", "collect")
    for module in (trainer_mod, collector_mod):  # in the trainer's thread; in the background (overlap_rollout)
        rollout = inside("rollout", timed("collect_rollout", module.collect_rollout))
        stack.enter_context(mock.patch.object(module, "collect_rollout", rollout))
    step = timed("env.step", env.step)

    def flagged_step(actions: torch.Tensor) -> Any:
        IN_TRAINING_STEP[0] = True
        try:
            return step(actions)
        finally:
            IN_TRAINING_STEP[0] = False

    env.step = flagged_step
    patch(env.sim, "step", "physics")
    features, timed_features = character_env.amp_features, timed("features", character_env.amp_features)
    stack.enter_context(mock.patch.object(
        character_env, "amp_features",
        lambda *a, **k: (timed_features if IN_TRAINING_STEP[0] else features)(*a, **k),
    ))  # fmt: skip
    patch(env, "sample_reference_amp_obs", "reference_windows")
    actor = tr.prefetch.actor if tr.prefetch is not None else tr.policy
    in_rollout = lambda: getattr(INSIDE, "rollout", False)  # noqa: E731  (not the evaluation's, nor PPO's)
    for policy in {id(tr.policy): tr.policy, id(actor): actor}.values():  # the acting copy too
        act = inside("act", timed_if(in_rollout, "policy.act", policy.act))
        stack.enter_context(mock.patch.object(policy, "act", act))
        value = timed_if(lambda: in_rollout() and not getattr(INSIDE, "act", False), "policy.value", policy.value)
        stack.enter_context(mock.patch.object(policy, "value", value))
    patch(RolloutStorage, "add", "storage.add")
    patch(tr, "update_discriminator", "update_discriminator")
    patch(tr, "compute_rewards", "compute_rewards")
    patch(trainer_mod, "compute_gae", "gae")
    patch(trainer_mod, "ppo_update", "ppo_update")
    patch(tr.policy.obs_norm, "update", "obs_norm.update")
    patch(trainer_mod, "style_distance", "train/style_distance")
    patch(tr, "periodic_eval", "periodic_eval")
    patch(tr, "save", "save")
    patch(RunLogger, "log", "log")
    patch(plots_mod, "plot_logged_curves", "plot")


def profile(env: str, variant: str, iterations: int) -> dict[str, Any]:
    """One variant's profile: phase times (s), calls, wall time, env steps and checkpoint size."""
    SPENT.clear()
    CPU.clear()
    CALLS.clear()
    probe = make_config(env, seed=0, **VARIANTS[variant])  # the variant's own iteration size (paper-size: 16x)
    cfg = make_config(env, steps=iterations * probe.steps_per_iteration, seed=0, **VARIANTS[variant])
    torch.set_num_threads(cfg.threads)
    with tempfile.TemporaryDirectory() as d, ExitStack() as stack:
        tr = trainer_mod.Trainer(cfg, Path(d) / "run")
        instrument(tr, stack)
        t0, c0 = time.perf_counter(), time.process_time()
        tr.train(progress=False)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        ckpt_mb = (Path(d) / "run" / "checkpoint.pt").stat().st_size / 1e6
    return {"cfg": cfg, "spent": dict(SPENT), "cpu_spent": dict(CPU), "calls": dict(CALLS), "wall": wall,
            "cpu": cpu, "steps": tr.steps, "iterations": tr.iteration, "checkpoint_mb": ckpt_mb}  # fmt: skip


def core_ceiling(steps: int, cpu_s: float, limit: float, cores: int) -> tuple[float, float]:
    """``(ideal physics core-seconds, ceiling)``: the most of the physics limit this much work allows on ``cores``.

    At the limit (``cores`` x the one-thread rate) the physics of ``steps`` env steps takes
    ``steps * cores / limit`` core-seconds. However the work is scheduled or overlapped, the wall time is at
    least ``cpu_s / cores``, so the fraction of the limit is at most ``(steps * cores / limit) / cpu_s``.
    A ceiling under a goal means the goal needs less work per step (or faster code), not more overlap.
    """
    ideal = steps * cores / limit
    return ideal, ideal / cpu_s


def physics_key(variant: str) -> tuple[tuple[str, Any], ...]:
    """A variant's environment-config overrides (``env_config.sim_hz`` -> ``sim_hz``): what its limit is measured at."""
    pre = "env_config."
    return tuple(sorted((k[len(pre) :], v) for k, v in VARIANTS[variant].items() if k.startswith(pre)))


def table(res: dict[str, Any], variant: str, limit: float, cores: int) -> list[str]:
    """The markdown lines of one variant's profile."""
    cfg, spent, calls, n, wall = res["cfg"], res["spent"], res["calls"], res["iterations"], res["wall"]
    cpu_spent, cpu = res["cpu_spent"], res["cpu"]
    rate = res["steps"] / wall
    ideal, ceiling = core_ceiling(res["steps"], cpu, limit, cores)
    lines = [
        f"**{variant}** (`{VARIANTS[variant] or 'the recipe'}`): num_envs {cfg.num_envs}, rollout "
        f"{cfg.rollout_steps}, actor/critic {cfg.ppo.actor_hidden}, disc {cfg.amp.hidden}, eval every "
        f"{cfg.eval_every}, checkpoint every {cfg.checkpoint_every}, torch threads {cfg.threads}. {n} iterations, "
        f"{res['steps']} env steps in {wall:.1f} s: **{rate:.0f} env-steps/s** including everything below, "
        f"**{rate / limit:.2f} of the physics limit**; checkpoint {res['checkpoint_mb']:.1f} MB.\n",
        f"CPU: {1e3 * cpu / n:.0f} core-ms per iteration over {cores} cores ({cpu / wall:.2f} cores busy on "
        f"average); physics at the limit would need {1e3 * ideal / n:.0f} of them, so however the phases were "
        f"overlapped this work allows at most **{ceiling:.2f} of the physics limit** (0.7 needs at most "
        f"{1e3 * ideal / 0.7 / n:.0f} core-ms per iteration). Idle threads that spin while waiting count as busy.\n",
        "| phase | inside | ms per iteration | CPU core-ms per iteration | share of the wall time | calls per "
        "iteration | what |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for phase, parent, what in PHASES:
        t, c = spent.get(phase, 0.0), cpu_spent.get(phase, 0.0)
        lines.append(f"| {phase} | {parent or ''} | {1e3 * t / n:.1f} | {1e3 * c / n:.1f} | {t / wall:.1%} | "
                     f"{calls.get(phase, 0) / n:.2f} | {what} |")  # fmt: skip
    top = sum(spent.get(p, 0.0) for p, parent, _ in PHASES if not parent)  # "-": inside other phases already
    top_cpu = sum(cpu_spent.get(p, 0.0) for p, parent, _ in PHASES if not parent)
    lines.append(f"| (not in any phase) | - | {1e3 * (wall - top) / n:.1f} | {1e3 * (cpu - top_cpu) / n:.1f} | "
                 f"{(wall - top) / wall:.1%} | | loop overhead, episode statistics, curriculum, run info and logger "
                 "setup (negative: phases overlapped in two threads) |")  # fmt: skip
    return [*lines, ""]


def main() -> None:
    """Measure the limit, profile each variant, measure the limit again; print the tables (or ``--json``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="humanoid-imitate")
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--variants", nargs="+", default=["recipe", "rollout"], choices=list(VARIANTS))
    ap.add_argument("--limit-seconds", type=float, default=5.0, help="mj_step seconds of each limit measurement")
    ap.add_argument("--json", action="store_true", help="print the numbers as JSON instead of appending to --out")
    ap.add_argument("--out", default="benchmarks/RESULTS.md")
    args = ap.parse_args()
    load_before = uptime()
    cores = os.cpu_count() or 1  # the trainer's simulator steps on every core
    clips = env_clips(args.env)
    physics = {physics_key(v) for v in args.variants}  # one limit per physics setting (a 300 Hz run has its own)
    before = {k: physics_limit(clips, args.env, args.limit_seconds, **dict(k)) for k in sorted(physics)}
    results = {v: profile(args.env, v, args.iterations) for v in args.variants}
    after = {k: physics_limit(clips, args.env, args.limit_seconds, **dict(k)) for k in sorted(physics)}
    limits = {k: cores * mean_limit([before[k], after[k]]).rsi.control_steps_per_s for k in physics}
    summary = {
        v: {"env_steps_per_s": r["steps"] / r["wall"], "limit_steps_per_s": limits[physics_key(v)],
            "fraction_of_limit": r["steps"] / r["wall"] / limits[physics_key(v)], "wall_s": r["wall"],
            "env_steps": r["steps"], "cpu_s": r["cpu"],
            "ceiling_fraction": core_ceiling(r["steps"], r["cpu"], limits[physics_key(v)], cores)[1],
            "ms_per_iteration": {k: 1e3 * t / r["iterations"] for k, t in r["spent"].items()}}
        for v, r in results.items()
    }  # fmt: skip
    if args.json:
        print(json.dumps({**summary[args.variants[-1]], "variant": args.variants[-1], "variants": summary}, indent=1))
        return
    load = uptime()
    lines = [
        f"\n## Where a training iteration's time goes, against the physics limit ({args.env}, "
        f"{datetime.date.today()})\n",
        f"Command: `.venv/bin/python benchmarks/trainer_profile.py --env {args.env} --iterations {args.iterations} "
        f"--variants {' '.join(args.variants)}`  ",
        f"Machine: {lscpu_model()}, {cores} cores; `uptime` before: {load_before}; after: {load}  ",
    ]
    for k in sorted(physics):
        lines.append(
            f"Physics limit{' at ' + str(dict(k)) if k else ''}: {cores} x the single-thread RSI control rate = "
            f"**{limits[k]:.0f} env-steps/s** (mean of before and after; {limit_line('before', before[k])}; "
            f"{limit_line('after', after[k])}).\n"
        )
    for v, r in results.items():
        lines += table(r, v, limits[physics_key(v)], cores)
    append_section(lines, args.out)


if __name__ == "__main__":
    main()
