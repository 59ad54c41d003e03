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
