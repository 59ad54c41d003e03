"""The learning benchmarks' timed loop (benchmarks/timed.py) on a real toy trainer, with a scripted clock."""

import itertools
import json

import pytest
import torch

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


def test_background_work_is_finished_inside_the_timed_window(tmp_path):
    timed = _timed()
    ticks = itertools.count(0.0, 5.0)  # 5 s per clock reading
    trainer = Trainer(make_config("toy-style", seed=0, overlap_rollout=True), tmp_path / "run")
    spent = timed.train_for_minutes(trainer, 1.0, "toy", clock=lambda: next(ticks), steps=5000)
    # 3 iterations reach 6144 steps; the 4th rollout, collecting beside the 3rd update, is joined before the
    # clock stops: its 2048 steps and its wait (one more reading) both count, so steps per second stays honest
    assert trainer.iteration == 3 and not trainer.prefetching
    assert trainer.steps == 4 * 2048 and spent == 3 * 5.0 + 5.0


def test_checkpoints_on_schedule_and_a_killed_run_resumes_exactly(tmp_path):
    timed = _timed()
    cfg = make_config("toy-style", seed=0)
    whole = Trainer(cfg, tmp_path / "whole")  # the run never killed: 12 iterations of 5 s
    ticks = itertools.count(0.0, 5.0)
    timed.train_for_minutes(whole, 1.0, "toy", log=tmp_path / "whole.jsonl", clock=lambda: next(ticks))

    run, log = tmp_path / "run", tmp_path / "run.jsonl"
    readings = itertools.count(0)

    def dies_in_iteration_8() -> float:  # two readings an iteration; the 15th starts the 8th
        k = next(readings)
        if k == 14:
            raise KeyboardInterrupt
        return 5.0 * (k // 2) + (5.0 if k % 2 else 0.0)

    killed = Trainer(cfg, run)
    try:
        timed.train_for_minutes(killed, 1.0, "toy", log=log, clock=dies_in_iteration_8, checkpoint_minutes=0.25)
    except KeyboardInterrupt:
        pass
    # checkpoints at 15 s and 30 s (iterations 3 and 6); iteration 7 was logged, then the run died
    snaps = sorted(p.name for p in (run / "checkpoints").glob("step_*.pt"))
    assert snaps == [f"step_{3 * 2048:012d}.pt", f"step_{6 * 2048:012d}.pt"]
    assert len(log.read_text().splitlines()) == 7

    resumed = Trainer.resume(run)
    assert resumed.steps == 6 * 2048
    spent = timed.resumed_seconds(log, resumed.steps)
    assert spent == 30.0 and len(log.read_text().splitlines()) == 6  # iteration 7's line dropped: it is redone
    ticks = itertools.count(100.0, 5.0)
    total = timed.train_for_minutes(resumed, 1.0, "toy", log=log, clock=lambda: next(ticks), spent=spent)
    assert total == 60.0 and resumed.iteration == 12  # the budget counts the 30 s before the kill
    assert [json.loads(ln)["train_s"] for ln in log.read_text().splitlines()] == [5.0 * k for k in range(1, 13)]
    for a, b in zip(whole.policy.state_dict().values(), resumed.policy.state_dict().values(), strict=True):
        assert torch.equal(a, b)  # the same policy as the run that was never killed


def test_resumed_seconds_of_a_missing_or_empty_log(tmp_path):
    timed = _timed()
    assert timed.resumed_seconds(tmp_path / "none.jsonl", 100) == 0.0
    log = tmp_path / "m.jsonl"
    log.write_text('{"step": 200, "train_s": 4.0}\n')
    assert timed.resumed_seconds(log, 100) == 0.0 and log.read_text() == ""  # nothing at or before the checkpoint


def test_a_killed_run_resumes_under_its_own_settings_and_is_refused_under_others(tmp_path):
    from ampkit.train.config import with_overrides
    from ampkit.train.trainer import Trainer

    timed = _timed()
    cfg = make_config("toy-style", seed=0)
    run = tmp_path / "run"
    first = Trainer(cfg, run)
    first.iterate()
    first.save()  # what the benchmark's checkpoint every CHECKPOINT_MINUTES leaves behind
    again = timed.resumed_trainer(run, cfg)
    assert again.steps == first.steps == 2048 and again.iteration == 1
    other = with_overrides(cfg, {"amp.grad_penalty": 40.0, "seed": 1})
    with pytest.raises(SystemExit, match=r"other settings \(amp\.grad_penalty: .* there, 40\.0 here, seed: 0 there, 1"):
        timed.resumed_trainer(run, other)


def test_flat_names_nested_fields_by_their_path():
    from ampkit.train.config import flat_dict

    assert flat_dict({"a": 1, "b": {"c": 2, "d": {"e": [3]}}}) == {"a": 1, "b.c": 2, "b.d.e": [3]}


def test_a_resumed_runs_callbacks_stay_on_the_grid_of_the_run_never_killed(tmp_path):
    timed = _timed()
    trainer = Trainer(make_config("toy-style", seed=0), tmp_path / "run")
    calls: list[float] = []
    ticks = itertools.count(0.0, 5.0)
    # resumed after 35 s of training, callbacks every 15 s: due at 45 s (not 35 + 15 = 50) and at the end
    spent = timed.train_for_minutes(
        trainer, 1.0, "toy", every_minutes=0.25, at_every=calls.append, clock=lambda: next(ticks), spent=35.0
    )
    assert calls == [45.0, 60.0] and spent == 60.0 and trainer.iteration == 5


def test_start_or_resume_starts_afresh_without_a_checkpoint_and_drops_a_stale_log(tmp_path):
    timed = _timed()
    run, log = tmp_path / "run", tmp_path / "run" / "bench_metrics.jsonl"
    run.mkdir()
    log.write_text('{"step": 4096, "train_s": 9.0}\n')  # left by another run without a checkpoint
    trainer, spent = timed.start_or_resume(run, make_config("toy-style", seed=0), log)
    assert trainer.steps == 0 and spent == 0.0 and not log.exists()


def test_humanoid_tasks_resumes_its_run_and_a_finished_one_trains_no_more(tmp_path):
    tasks = benchmark_module("humanoid_tasks")
    cfg, run = make_config("toy-style", seed=0), tmp_path / "run"
    first, spent = tasks.train_for(cfg, "toy", 0.002, run)  # 0.12 s of training, then its checkpoint
    lines = (run / "bench_metrics.jsonl").read_text().splitlines()
    assert first.iteration == len(lines) >= 1 and spent == json.loads(lines[-1])["train_s"] >= 0.12
    again, spent_again = tasks.train_for(cfg, "toy", 0.002, run)  # the same budget: already spent
    assert (again.iteration, spent_again) == (first.iteration, spent)  # the seconds read back, not a new run's
    assert (run / "bench_metrics.jsonl").read_text().splitlines() == lines
    longer = 2.5 * spent / 60  # a longer budget (in minutes) goes on from the checkpoint
    more, spent_more = tasks.train_for(cfg, "toy", longer, run)
    log = [json.loads(ln) for ln in (run / "bench_metrics.jsonl").read_text().splitlines()]
    assert more.iteration == len(log) > first.iteration and spent_more >= 2.5 * spent
    assert [r["step"] for r in log] == [2048 * k for k in range(1, more.iteration + 1)]
    assert log[: len(lines)] == [json.loads(ln) for ln in lines]
