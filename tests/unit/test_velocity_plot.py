"""The heading video's numbers and plot: goal schedules, per-goal speed ratios, floor arrows, the plot panel."""

import math

import numpy as np
import pytest
import torch

from ampkit.errors import ConfigError
from ampkit.eval.velocity_plot import beside, direction_deg, figure_panel, velocity_figure
from ampkit.state import BodyState
from ampkit.train.task_episode import HeadingEpisode, HeadingTarget, goal_arrows, parse_targets, segment_summary


def test_parse_targets_and_its_errors():
    assert parse_targets("0:0:1, 4:90:1.5") == (HeadingTarget(0.0, 0.0, 1.0), HeadingTarget(4.0, 90.0, 1.5))
    for bad, why in [
        ("1:0:1", "must start at 0 s"),
        ("0:0:1,0:90:1", "times must increase"),
        ("0:left:1", "is not SECONDS:DEGREES:SPEED"),
        ("0:0", "is not SECONDS:DEGREES:SPEED"),
        ("0:0:-1", "speed >= 0"),
        ("0:nan:1", "finite numbers"),
    ]:
        with pytest.raises(ConfigError, match=why):
            parse_targets(bad)


def _episode(fps=10.0):
    """4 s at 10 fps: goal +x at 1 m/s for 2 s, then +y at 1.5 m/s; the body moves at (0.8, 0) then (0.6, 0.6).

    A goal set at 2 s drives the step after frame 20, so frame 20 (the step before) still has the first.
    """
    t = np.arange(41) / fps
    first = t <= 2.0 + 1e-9
    target_dir = np.where(first[:, None], [1.0, 0.0], [0.0, 1.0])
    target_speed = np.where(first, 1.0, 1.5)
    com_vel = np.where(first[:, None], [0.8, 0.0], [0.6, 0.6])
    root = np.zeros((41, 3))
    root[:, 0] = np.arange(41) * 0.1  # x = 0.1 k
    z = torch.zeros
    states = BodyState(
        root_pos=torch.tensor(root), root_rot=z(41, 4), root_lin_vel=z(41, 3), root_ang_vel=z(41, 3),
        dof_pos=z(41, 1), dof_vel=z(41, 1), body_pos=z(41, 2, 3), body_rot=z(41, 2, 4),
    )  # fmt: skip
    return HeadingEpisode(states, target_dir, target_speed, com_vel, fps)


def test_segment_summary_by_hand():
    ep = _episode()
    goals = (HeadingTarget(0.0, 0.0, 1.0), HeadingTarget(2.0, 90.0, 1.5))
    first, second = segment_summary(ep, goals, settle=0.5)
    assert first["speed_along"] == pytest.approx(0.8) and first["speed_ratio"] == pytest.approx(0.8)
    assert first["direction_error"] == pytest.approx(0.0, abs=1e-6)
    # (0.6, 0.6) along +y: 0.6 m/s of 1.5 (ratio 0.4), 45 degrees off the goal
    assert second["speed_along"] == pytest.approx(0.6) and second["speed_ratio"] == pytest.approx(0.4)
    assert second["direction_error"] == pytest.approx(45.0)


def test_goal_arrows_start_at_the_root_and_scale_with_speed():
    a = goal_arrows(_episode(), length=0.6, height=0.05)  # at least 0.4 m
    assert a.shape == (41, 2, 3)
    np.testing.assert_allclose(a[10, 0], [1.0, 0.0, 0.05])  # the root at frame 10 is at x = 1.0
    np.testing.assert_allclose(a[10, 1], [1.6, 0.0, 0.05])  # +x, 0.6 m at 1 m/s
    np.testing.assert_allclose(a[30, 1] - a[30, 0], [0.0, 0.9, 0.0])  # +y, 0.6 * 1.5 m


def test_direction_unwraps_a_full_turn():
    v = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]])
    np.testing.assert_allclose(direction_deg(v), [0.0, 90.0, 180.0, 270.0, 360.0])


def test_panel_columns_follow_the_time_axis_and_the_cursor_is_drawn():
    ep = _episode()
    fig = velocity_figure(ep.times, ep.target_dir, ep.target_speed, ep.com_vel, "test")
    ax = fig.axes[0]
    panel, column, rows = figure_panel(fig, 120)
    assert panel.shape[0] == 120 and panel.shape[1] % 2 == 0 and panel.dtype == np.uint8
    x0, x1 = ax.get_xlim()
    box = ax.get_position()
    width = round(fig.get_size_inches()[0] * 120 / fig.get_size_inches()[1])
    assert abs(column(x0) - box.x0 * width) <= 1 and abs(column(x1) - box.x1 * width) <= 1
    assert column(x0) < column(2.0) < column(x1)
    # halfway in time is halfway between the axes' edges
    assert abs(column((x0 + x1) / 2) - (column(x0) + column(x1)) / 2) <= 1
    assert 0 <= rows[0] < rows[1] <= 120
    frame = np.zeros((130, 64, 3), dtype=np.uint8)
    out = beside(frame, panel, column(2.0), rows)
    assert out.shape == (130, 64 + panel.shape[1], 3)
    top = (130 - 120) // 2
    np.testing.assert_array_equal(out[top + rows[0], 64 + column(2.0)], [200, 30, 30])
    assert not np.array_equal(out[top + rows[0] - 1, 64 + column(2.0)], [200, 30, 30]) or rows[0] == 0
    with pytest.raises(ConfigError, match="need t"):
        velocity_figure(ep.times, ep.target_dir[:5], ep.target_speed, ep.com_vel)


def test_speed_along_is_the_projection():
    ep = _episode()
    assert ep.speed_along()[0] == pytest.approx(0.8) and ep.speed_along()[-1] == pytest.approx(0.6)
    assert ep.times[-1] == pytest.approx(4.0) and math.isclose(ep.fps, 10.0)
