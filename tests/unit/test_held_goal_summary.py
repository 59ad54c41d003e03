"""The held-goal summary (ampkit.eval.held_goal.held_goal_summary) on numbers worked out by hand."""

import math

import pytest
import torch

from ampkit.eval.held_goal import held_goal_summary


def test_speed_ratios_direction_error_and_falls_by_hand():
    # two envs, 4 steps, the first left out. Env 0's goal is +x at 1 m/s: its settled velocities (1, 0), (1, 1) and
    # (1, -1) go 1 m/s along it (ratio 1) and point 0, 45 and 45 degrees off. Env 1's goal is +y at 2 m/s:
    # (0, 0.05), (0, 1.95) and (1, 1) average (0.05 + 1.95 + 1) / 3 = 1 m/s along it (ratio 0.5); the first is
    # too slow for a direction, the others point 0 and 45 degrees off.
    direction = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    velocity = torch.tensor([
        [[5.0, 5.0], [0.0, 3.0]],
        [[1.0, 0.0], [0.0, 0.05]],
        [[1.0, 1.0], [0.0, 1.95]],
        [[1.0, -1.0], [1.0, 1.0]],
    ])  # fmt: skip
    out = held_goal_summary(velocity, direction, torch.tensor([1.0, 2.0]), torch.tensor([False, True]), 1)
    assert out["held_speeds"] == [1.0, 2.0]
    assert out["held_speed_ratio_by_speed"] == pytest.approx([1.0, 0.5])
    assert out["held_speed_ratio"] == pytest.approx(0.75)
    assert out["held_speed_ratio_std"] == pytest.approx(0.25)
    assert out["held_direction_error_deg"] == pytest.approx((0 + 45 + 45 + 0 + 45) / 5)
    assert out["held_fall_rate"] == 0.5


def test_envs_at_one_speed_are_averaged_and_standing_has_no_direction():
    velocity = torch.zeros(3, 4, 2)
    velocity[1:, :, 0] = torch.tensor([0.02, 0.04, 0.06, 0.0])  # all below 0.1 m/s: no direction to judge
    out = held_goal_summary(
        velocity, torch.tensor([[1.0, 0.0]] * 4), torch.tensor([0.05, 0.1, 0.05, 0.1]),
        torch.zeros(4, dtype=torch.bool), 1,
    )  # fmt: skip
    assert out["held_speed_ratio_by_speed"] == pytest.approx([(0.4 + 1.2) / 2, (0.4 + 0.0) / 2])
    assert math.isnan(out["held_direction_error_deg"])
    assert out["held_fall_rate"] == 0.0
    with pytest.raises(ValueError, match="settle=3"):
        held_goal_summary(velocity, torch.zeros(4, 2), torch.ones(4), torch.zeros(4), 3)
