"""The learning benchmarks' timed loop (benchmarks/timed.py) on a real toy trainer, with a scripted clock."""

import itertools
import json

from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer
from bench_modules import benchmark_module


def _timed():
    return benchmark_module("timed")


def test_budget_callbacks_and_log(tmp_path):
    timed = _timed()
    ticks = itertools.count(0.0, 5.0)  # each reading is 5 s after the last: 5 s per iteration
    trainer = Trainer(make_config("toy-style", seed=0), tmp_path / "run")
    calls: list[float] = []
    log = tmp_path / "metrics.jsonl"
    spent = timed.train_for_minutes(
        trainer, 1.0, "toy", every_minutes=0.25, at_every=calls.append, log=log, clock=lambda: next(ticks)
    )
    assert spent == 60.0 and trainer.iteration == 12  # 12 iterations of 5 s reach the 60 s budget
    assert calls == [15.0, 30.0, 45.0, 60.0]  # every 15 s of training time, the last at the end
    lines = [json.loads(ln) for ln in log.read_text().splitlines()]
    assert [r["train_s"] for r in lines] == [5.0 * k for k in range(1, 13)]
    assert lines[-1]["step"] == trainer.steps == 12 * 64 * 32
    assert any((tmp_path / "run").glob("**/*.pt"))  # the trainer's checkpoint at the end


def test_a_budget_of_env_steps_ignores_the_clock(tmp_path):
    timed = _timed()
    ticks = itertools.count(0.0, 100.0)  # 100 s per iteration: a minutes budget would stop after one
    trainer = Trainer(make_config("toy-style", seed=0), tmp_path / "run")
    calls: list[float] = []
    spent = timed.train_for_minutes(
        trainer, 1.0, "toy", every_minutes=10.0, at_every=calls.append, clock=lambda: next(ticks), steps=5000
    )
    # 2048 env steps an iteration (64 envs x 32): 3 iterations, 6144 steps, are the first at or past 5000
    assert trainer.iteration == 3 and trainer.steps == 6144 and spent == 300.0
    assert calls == [300.0]  # never due by time (10 min), once at the end
    again = timed.train_for_minutes(trainer, 1.0, "toy", clock=lambda: next(ticks), steps=6144)
    assert again == 0.0 and trainer.iteration == 3  # a resumed trainer already at its budget trains no more
