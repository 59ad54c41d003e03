"""The humanoid walk benchmark's resume: the evaluations a killed run keeps."""

import json

import pytest

from bench_modules import benchmark_module


def test_a_resume_keeps_the_evaluations_made_up_to_its_checkpoint(tmp_path):
    walk = benchmark_module("humanoid_walk")
    path = tmp_path / "bench_evals.json"
    rows = [{"minutes": 0.0, "steps": 0}, {"minutes": 10.1, "steps": 40960}, {"minutes": 20.0, "steps": 81920}]
    path.write_text(json.dumps(rows))
    assert walk.evaluations_until(path, 40960) == rows[:2]  # the row past the checkpoint is made again
    assert walk.evaluations_until(path, 81920) == rows
    with pytest.raises(SystemExit, match=r"has a checkpoint but no bench_evals.json; give another --run-dir"):
        walk.evaluations_until(tmp_path / "other" / "bench_evals.json", 0)


def test_interval_table_means_each_interval_and_names_it_in_minutes(tmp_path):
    walk = benchmark_module("humanoid_walk")
    log = tmp_path / "bench_metrics.jsonl"
    rows = [
        {"step": 100, "train_s": 5.0, "episode/length": 10.0, "reward/style": 0.5, "perf/steps_per_s": 1000.0},
        {"step": 200, "train_s": 11.0, "episode/length": 20.0, "reward/style": 0.3, "perf/steps_per_s": 2000.0},
        {"step": 300, "train_s": 13.0, "episode/length": 30.0, "reward/style": 0.1, "perf/steps_per_s": 3000.0},
    ]
    log.write_text("".join(json.dumps(r) + "\n" for r in rows))
    # 12 s intervals of a 24 s budget: 0-0.2 min holds the first two rows, 0.2-0.4 the third
    table = walk.interval_table(log, 12.0, 24.0)
    assert table[2] == "| 0-0.2 | 200 | 15.0 | 0.400 | nan / nan | 1500 |"
    assert table[3] == "| 0.2-0.4 | 300 | 30.0 | 0.100 | nan / nan | 3000 |"
