"""Scripted movers' task returns against closed forms worked out by hand (erf integrals, a 44-step approach)."""

import math

import pytest

from ampkit.envs.tasks import TaskConfig
from ampkit.errors import ConfigError
from ampkit.eval.task_bounds import scripted_return, task_bounds


def test_heading_standing_is_the_mean_of_exp_quarter_v2_over_the_speed_range() -> None:
    # r = exp(-0.25 v*^2) at zero velocity, v* ~ U[a, b]: (1/(b-a)) * sqrt(pi) * (erf(b/2) - erf(a/2))
    a, b = 1.0, 4.0
    expected = math.sqrt(math.pi) * (math.erf(b / 2) - math.erf(a / 2)) / (b - a)  # 0.2805
    got = scripted_return(TaskConfig(name="heading", speed_range=(a, b)), 0.0, num_envs=20000, steps=3)
    assert got == pytest.approx(expected, abs=0.004)


def test_heading_standing_with_the_robot_kernel() -> None:
    # quadruped-robust's k = 4 over the curriculum's top range U[0, 0.8]: (1/0.8) * sqrt(pi)/4 * erf(1.6)
    expected = math.sqrt(math.pi) / 4 * math.erf(1.6) / 0.8  # 0.5407 (k = 0.25 would give 0.948)
    cfg = TaskConfig(name="heading", speed_range=(0.0, 0.8), speed_kernel=4.0)
    assert scripted_return(cfg, 0.0, num_envs=20000, steps=3) == pytest.approx(expected, abs=0.004)


def test_heading_obeying_scores_one() -> None:
    cfg = TaskConfig(name="heading", speed_range=(1.0, 4.0), change_seconds=0.5)  # many redraws
    assert scripted_return(cfg, 1.0, num_envs=64, steps=60) == pytest.approx(1.0, abs=1e-6)


def test_location_standing_closed_form() -> None:
    # targets r ~ U[1, 5] never come within 0.5 m: 0.7 E[exp(-r^2/2)] + 0.3 exp(-v*^2), v* = 1
    mean_gauss = math.sqrt(math.pi / 2) * (math.erf(5 / math.sqrt(2)) - math.erf(1 / math.sqrt(2))) / 4
    expected = 0.7 * mean_gauss + 0.3 * math.exp(-1.0)  # 0.0696 + 0.1104 = 0.1800
    got = scripted_return(TaskConfig(name="location", speed_range=(1.0, 1.0)), 0.0, num_envs=20000, steps=3)
    assert got == pytest.approx(expected, abs=0.003)


def test_location_obeying_walks_two_metre_legs() -> None:
    # every target 2 m away, 1 m/s at 30 Hz: after step k the distance is 2 - k/30; the target is
    # redrawn once it is under 0.55 m (k = 44), so 88 steps are two identical 44-step legs at full speed
    cfg = TaskConfig(name="location", speed_range=(1.0, 1.0), location_radius=(2.0, 2.0), reach_radius=0.55)
    leg = [0.7 * math.exp(-0.5 * (2 - k / 30) ** 2) + 0.3 for k in range(1, 45)]
    got = scripted_return(cfg, 1.0, num_envs=8, steps=88)
    assert got == pytest.approx(sum(leg) / len(leg), abs=1e-4)


def test_bounds_order_and_imitate_refused() -> None:
    b = task_bounds(TaskConfig(name="location", speed_range=(1.0, 1.0)), num_envs=64, steps=90)
    assert 0.1 < b.standing < b.obeying < 1.0
    with pytest.raises(ConfigError, match="heading' or 'location"):
        scripted_return(TaskConfig(), 1.0)


def test_progress_and_the_table_s_task_from_file_name() -> None:
    from pathlib import Path

    from ampkit.eval.task_bounds import TaskBounds
    from bench_modules import benchmark_module

    table = benchmark_module("task_bounds_table")
    assert TaskBounds(standing=0.2, obeying=0.8).progress(0.5) == pytest.approx(0.5)
    assert TaskBounds(standing=0.2, obeying=0.8).progress(0.1) == pytest.approx(-1 / 6)
    assert table.task_name(Path("tasks_location-walkrun_s0.json")) == "location"
    assert table.task_name(Path("tasks_heading-walkrun+startgoal_s0.json")) == "heading"
    with pytest.raises(ValueError, match="names no task"):
        table.task_name(Path("tasks_walk_s0.json"))
