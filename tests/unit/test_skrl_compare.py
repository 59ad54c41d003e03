"""The skrl comparison's run order and summary (benchmarks/skrl_compare.py), on hand numbers."""

import math

import pytest

from bench_modules import benchmark_module

sc = benchmark_module("skrl_compare")


def test_schedule_alternates_the_order_of_each_pair():
    assert sc.schedule(["ampkit", "skrl"], 3) == [
        (0, "ampkit"),
        (0, "skrl"),
        (1, "skrl"),
        (1, "ampkit"),
        (2, "ampkit"),
        (2, "skrl"),
    ]
    assert sc.schedule(["skrl"], 2) == [(0, "skrl"), (1, "skrl")]


def run(trainer: str, position: int, rate: float) -> dict:
    return {"trainer": trainer, "position": position, "env_steps_per_s": rate}


def test_summary_means_spread_ratio_and_positions():
    runs = [run("ampkit", 0, 2000), run("skrl", 1, 1500), run("skrl", 0, 2100), run("ampkit", 1, 1600)]
    s = sc.summarise(runs)
    assert s["trainers"]["ampkit"]["mean"] == pytest.approx(1800)
    assert s["trainers"]["skrl"]["mean"] == pytest.approx(1800)
    # sample sd of {2000, 1600}: |2000 - 1600| / sqrt(2)
    assert s["trainers"]["ampkit"]["sd"] == pytest.approx(400 / math.sqrt(2))
    assert s["ratio"] == pytest.approx(1.0)
    assert s["by_position"] == {"ampkit|0": 2000, "ampkit|1": 1600, "skrl|1": 1500, "skrl|0": 2100}


def test_summary_single_trainer_has_no_ratio():
    s = sc.summarise([run("ampkit", 0, 900)])
    assert s["trainers"]["ampkit"] == {"runs": 1, "mean": 900, "sd": 0.0}
    assert s["ratio"] is None
