"""The sweep's plot: a panel per metric (style, task, falls, each safety term), means and error bars of the rows."""

import numpy as np
import pytest

from ampkit.train.sweep import _cell, aggregate
from ampkit.train.sweep_plot import panel_keys, save_sweep_figure, sweep_figure


def trials():
    # two seeds per weight; hand numbers: task_return 10 and 14 at w 0.2 -> mean 12, sample std 2*sqrt(2)
    out = []
    for w, task, torque in ((0.2, (10.0, 14.0), (1.0, 3.0)), (0.8, (4.0, 6.0), (5.0, 5.0))):
        for seed in (0, 1):
            out.append({"w_style": w, "w_task": 1 - w, "seed": seed, "style_distance": 5.0 - 4 * w,
                        "task_return": task[seed], "fall_rate": 0.0, "safety/torque": torque[seed],
                        "safety/reward": -0.1 * torque[seed], "label": "not a number"})  # fmt: skip
    return out


def test_one_panel_per_metric_with_the_means_and_sample_stds():
    rows = aggregate(trials())
    assert panel_keys(rows) == ["style_distance", "task_return", "fall_rate", "safety/reward", "safety/torque"]
    fig = sweep_figure(rows)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == panel_keys(rows)
    by = {ax.get_title(): ax for ax in axes}
    x, y = (np.asarray(a, dtype=float) for a in by["task_return"].lines[0].get_data())
    np.testing.assert_allclose(x, [0.2, 0.8])
    np.testing.assert_allclose(y, [12.0, 5.0])
    # the error bar of w 0.2 spans mean +- 2 sqrt(2) (numpy.std(ddof=1) of 10 and 14)
    segs = by["task_return"].collections[0].get_segments()
    assert segs[0][:, 1] == pytest.approx([12 - 2 * 2**0.5, 12 + 2 * 2**0.5])
    torque = np.asarray(by["safety/torque"].lines[0].get_ydata(), dtype=float)
    np.testing.assert_allclose(torque, [2.0, 5.0])
    assert by["style_distance"].get_yscale() == "log" and by["task_return"].get_yscale() == "linear"
    assert len(fig.axes) == 6 and not fig.axes[5].get_visible()  # 5 panels on a 2 x 3 grid
    assert "std over 2 seeds" in fig._suptitle.get_text()


def test_saved_figure_is_a_png(tmp_path):
    path = save_sweep_figure(aggregate(trials()), tmp_path / "sweep.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000


def test_a_task_with_a_heading_gets_its_speed_and_reset_falls_panels_beside_the_task():
    rows = aggregate([{**t, "task/speed_along": 0.6 - 0.5 * t["w_style"], "reset_fall_rate": 0.01} for t in trials()])
    assert panel_keys(rows)[:5] == ["style_distance", "task_return", "task/speed_along", "fall_rate", "reset_fall_rate"]
    by = {ax.get_title(): ax for ax in sweep_figure(rows).axes if ax.get_visible()}
    np.testing.assert_allclose(np.asarray(by["task/speed_along"].lines[0].get_ydata(), dtype=float), [0.5, 0.2])


def test_log_error_bars_stay_on_the_axis_and_the_title_counts_the_seeds():
    from ampkit.train.sweep_plot import error_bars, seeds_title

    # 776 +- 800 (w0.5 of the quadruped trade-off): down to a tenth of the mean on a log axis, the full std up
    assert error_bars([776.0, 66.1], [800.0, None], log=True) == ([776.0 * 0.9, 0.0], [800.0, 0.0])
    assert error_bars([776.0], [800.0], log=False) == ([800.0], [800.0])  # a linear axis may go below 0
    assert error_bars([10.0], [2.0], log=True) == ([2.0], [2.0])
    # a fall rate of 0.25 +- 0.35 over two seeds (0 and 0.5): the bar stops at 0 below, the full std above
    assert error_bars([0.25, 0.0], [0.35, 0.0], log=False, floor=True) == ([0.25, 0.0], [0.35, 0.0])
    assert error_bars([0.25], [0.1], log=False, floor=True) == ([0.1], [0.1])
    assert seeds_title([{"seeds": [0, 1]}, {"seeds": [0]}]) == (
        "style-weight trade-off (error bars: std over 1-2 seeds, none for one)"
    )
    assert seeds_title([{"seeds": [0, 1]}] * 2) == "style-weight trade-off (error bars: std over 2 seeds)"
    assert seeds_title([{"seeds": [0]}]) == "style-weight trade-off"


def test_rates_and_safety_magnitudes_are_nonnegative_but_the_task_and_the_safety_reward_are_not():
    from ampkit.train.sweep_plot import nonnegative

    assert all(nonnegative(k) for k in ("fall_rate", "pose_error_dtw", "safety/torque", "safety/foot_impact"))
    assert [nonnegative(k) for k in ("task_return", "task/speed_along", "safety/reward")] == [False] * 3


def test_a_trials_episode_spread_does_not_replace_the_spread_over_seeds():
    # a character env's trial row holds pose_error_dtw and its spread over 4 episodes, pose_error_dtw_std
    trials = [{"w_style": 0.5, "seed": s, "pose_error_dtw": e, "pose_error_dtw_std": sd}
              for s, e, sd in ((0, 0.1, 0.01), (1, 0.3, 0.03))]  # fmt: skip
    (row,) = aggregate(trials)
    assert row["pose_error_dtw"] == pytest.approx(0.2)
    assert row["pose_error_dtw_std"] == pytest.approx(0.2 / 2**0.5)  # std of 0.1 and 0.3, ddof 1: 0.1414 (not 0.02)
    assert "pose_error_dtw_std_std" not in row
    assert _cell(row, "pose_error_dtw") == "0.2 ± 0.14"
    (one,) = aggregate(trials[:1])
    assert one["pose_error_dtw_std"] is None and _cell(one, "pose_error_dtw") == "0.1"  # one seed: the mean alone
