"""End to end: the heading task's reward teaches a walking humanoid to follow a heading, style kept.

Slow (PREFIX + 2 x BRANCH = 1300 iterations, 5.3M env steps, 35 minutes on 2 idle cores):
``pytest -m slow -s tests/learning/test_humanoid_heading.py``.

Design. From scratch the humanoid needs about 2M env steps to stay up at all, and until then the
task weight changes nothing measurable (three earlier pilots, RESULTS "Style with tasks"). So one
task-free run (``amp.w_task 0``, ``amp.w_style 1``: the goals are in the observation, the heading
reward is computed but weighted 0) first learns the walk for PREFIX iterations (2.05M env steps);
from its exact state two branches continue for BRANCH iterations each (1.64M env steps): the
task-free baseline, and the environment's recipe (``amp.w_task 0.5``, ``amp.w_style 0.5``). Read:

- the task return, the training batch's mean per-step heading reward ``exp(-0.25 (v* - d*.v)^2)``
  (the paper's normalised return, 0 to 1) over each branch's last TAIL iterations;
- a deterministic evaluation of each branch on the same EPISODES 10 s episodes (evenly spaced
  phases of the walk clip, goals uniform over the circle at 0.5-1.5 m/s and redrawn during the
  episode by the same draws): the mean centre-of-mass speed along the commanded direction, and falls;
- the style reward (the discriminator's ``-log(1 - D)``) over the last TAIL iterations, against the
  floor the walker had when the task was switched on (the prefix's last TAIL iterations).

Measured (seed 0, 2026-12-21, AMD EPYC, 2 cores; by a pilot script outside the repo that ran
these functions and also evaluated every 50 iterations, the random state restored around each):
the prefix ends with a style reward of 0.550, a speed along the goal of -0.077 m/s (it walks
without regard to the goal) and no falls. After the branches:

==========================  =========  =====
reading                     task-free  task
==========================  =========  =====
task return (training)      0.717      0.791
speed along the goal, m/s   -0.096     0.033
eval task return            0.682      0.708
falls (of 64)               0          0
style reward                0.708      0.624
==========================  =========  =====

The task branch pulled ahead only after about 250 of its iterations: its training task return led
by 0.01-0.02 at 50-200 iterations (within the baseline's drift), by 0.064 at 300 (0.752 against
0.688). Noise: the task-free branch's speed along the goal moved between -0.19 and -0.03 m/s over
its eight evaluations (sd 0.05), its training task return between 0.666 and 0.717.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
import torch
from iteration_stats import mean_of

from ampkit.eval.episodes import run_episodes, start_times
from ampkit.train.recipes import make_config
from ampkit.train.rollout import eval_env_for
from ampkit.train.trainer import Trainer

PREFIX = 500
BRANCH = 400
TAIL = 20
EPISODES = 64
SECONDS = 10.0
EVAL_SEED = 4242
TASK_FREE = {"amp.w_task": 0.0, "amp.w_style": 1.0}
TASK_MARGIN = 0.04  # measured gap 0.074; the baseline's own drift over its branch was 0.05
SPEED_MARGIN = 0.05  # m/s; measured gap 0.129, the baseline's evaluation-to-evaluation sd 0.05
MAX_FALLS = 2 / EPISODES  # measured 0


def heading_eval(trainer: Trainer) -> dict[str, float]:
    """Task return, speed along the goal (mean and standard error over episodes) and fall rate.

    The global torch random state is restored afterwards, so an evaluation between iterations leaves
    the training run exactly as it was.
    """
    rng = torch.get_rng_state()
    env = eval_env_for(trainer.cfg, EPISODES, SECONDS, EVAL_SEED)
    clips, times = start_times(env.lib.clip_duration, EPISODES, 0, torch.Generator().manual_seed(EVAL_SEED))
    eps = run_episodes(trainer.policy, env, clips, times, round(SECONDS / env.dt))
    torch.set_rng_state(rng)
    ret = np.array([float(ep.task_rewards.mean()) for ep in eps])
    along = np.array([float(ep.task_speed.mean()) for ep in eps])
    n = len(eps)
    return {
        "task_return": float(ret.mean()),
        "task_return_se": float(ret.std(ddof=1) / n**0.5),
        "speed_along": float(along.mean()),
        "speed_along_se": float(along.std(ddof=1) / n**0.5),
        "fall_rate": float(np.mean([ep.fell for ep in eps])),
    }


def walk_prefix(iterations: int = PREFIX) -> tuple[Trainer, list[dict[str, float]]]:
    """The task-free run that learns the walk first; the trainer and its iteration statistics."""
    trainer = Trainer(make_config("humanoid-heading", seed=0, **TASK_FREE))
    return trainer, [trainer.iterate() for _ in range(iterations)]


def branch_from(state: dict[str, Any], overrides: dict[str, float]) -> Trainer:
    """A trainer with ``overrides`` on the recipe that continues exactly from ``state`` (a deep copy)."""
    trainer = Trainer(make_config("humanoid-heading", seed=0, **overrides))
    trainer.load_state_dict(copy.deepcopy(state))
    return trainer


@pytest.mark.slow
@pytest.mark.timeout(3600)  # 35 minutes; pyproject's default limit is 10
def test_heading_reward_teaches_a_walker_to_steer_and_keeps_its_style():
    n_threads = torch.get_num_threads()
    try:
        prefix, rows = walk_prefix()
        style_floor = mean_of("reward/style", rows[-TAIL:])
        state = prefix.state_dict()  # each branch loads a deep copy of it
        del prefix
        results = {}
        for name, overrides in (("task-free", TASK_FREE), ("task", {})):
            trainer = branch_from(state, overrides)
            rows = [trainer.iterate() for _ in range(BRANCH)]
            results[name] = {**heading_eval(trainer), "task_train": mean_of("reward/task", rows[-TAIL:]),
                             "style": mean_of("reward/style", rows[-TAIL:])}  # fmt: skip
            del trainer
    finally:
        torch.set_num_threads(n_threads)
    free, task = results["task-free"], results["task"]
    print(f"\nstyle reward at the branch point {style_floor:.4f}")
    for name, r in results.items():
        print(f"{name}: " + ", ".join(f"{k} {v:.4f}" for k, v in r.items()))
    assert task["task_train"] >= free["task_train"] + TASK_MARGIN
    assert task["speed_along"] >= free["speed_along"] + SPEED_MARGIN
    assert task["fall_rate"] <= MAX_FALLS
    assert task["style"] >= style_floor
