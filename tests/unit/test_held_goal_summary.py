"""The held-goal summary (ampkit.eval.held_goal.held_goal_summary) on numbers worked out by hand."""

import math

import pytest
import torch

from ampkit.eval.held_goal import held_goal_summary


def test_speed_ratios_direction_error_and_falls_by_hand():
    # two envs, 4 steps, the first left out: env 0 goes 1 m/s along a 1 m/s goal (ratio 1), env 1 averages
    # (1 + 0.5 + 1.5) / 3 = 1 m/s along a 2 m/s goal (ratio 0.5)
    along = torch.tensor([[9.0, 0.0], [1.0, 1.0], [1.0, 0.5], [1.0, 1.5]])
    direction = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    # env 0's settled velocities point 0, 45 and 90 degrees off +x; env 1's: too slow (left out), 90 and 45 off +y
    velocity = torch.tensor([
        [[5.0, 5.0], [0.0, 3.0]],
        [[1.0, 0.0], [0.0, 0.05]],
        [[1.0, 1.0], [-1.0, 0.0]],
        [[0.0, 1.0], [1.0, 1.0]],
    ])  # fmt: skip
    out = held_goal_summary(along, velocity, direction, torch.tensor([1.0, 2.0]), torch.tensor([False, True]), 1)
    assert out["held_speeds"] == [1.0, 2.0]
    assert out["held_speed_ratio_by_speed"] == pytest.approx([1.0, 0.5])
    assert out["held_speed_ratio"] == pytest.approx(0.75)
    assert out["held_speed_ratio_std"] == pytest.approx(0.25)
    assert out["held_direction_error_deg"] == pytest.approx((0 + 45 + 90 + 90 + 45) / 5)
    assert out["held_fall_rate"] == 0.5


def test_envs_at_one_speed_are_averaged_and_standing_has_no_direction():
    along = torch.zeros(3, 4)
    along[1:] = torch.tensor([0.2, 0.4, 0.6, 0.0])  # along 0.5 m/s goals twice, along 1 m/s goals twice
    out = held_goal_summary(
        along, torch.zeros(3, 4, 2), torch.tensor([[1.0, 0.0]] * 4), torch.tensor([0.5, 1.0, 0.5, 1.0]),
        torch.zeros(4, dtype=torch.bool), 1,
    )  # fmt: skip
    assert out["held_speed_ratio_by_speed"] == pytest.approx([(0.4 + 1.2) / 2, (0.4 + 0.0) / 2])
    assert math.isnan(out["held_direction_error_deg"])
    assert out["held_fall_rate"] == 0.0
    with pytest.raises(ValueError, match="settle=3"):
        held_goal_summary(along, torch.zeros(3, 4, 2), torch.zeros(4, 2), torch.ones(4), torch.zeros(4), 3)
