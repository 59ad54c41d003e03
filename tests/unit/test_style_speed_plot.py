"""Per-style speed over target speed from a training log, against hand-computed means, and its image."""

import numpy as np

from ampkit.eval.style_speed_plot import save_style_speed_image, style_speed_figure, style_speed_ratios

NAN = float("nan")
METRICS = {
    "step": np.array([10.0, 20.0, 30.0, 40.0, 50.0]),
    "task/pace/speed_along": np.array([0.5, 0.5, 0.0, 1.0, NAN]),  # the last line lacks the field
    "task/pace/target_speed": np.array([1.0, 1.0, 1.0, 0.5, NAN]),
    "task/free/speed_along": np.array([0.0, 0.0, 0.0, 0.0, 0.0]),
    "task/free/target_speed": np.array([0.0, 0.0, 0.3, 0.3, 0.3]),  # no environment had free at first: 0
}


def test_ratios_are_windowed_means_of_speed_over_target():
    out = style_speed_ratios(METRICS, ("pace", "trot", "free"), window=2)
    assert set(out) == {"pace", "free"}  # trot was never logged
    steps, ratio = out["pace"]
    # windows of rows 0-1, 1-2, 2-3: speeds 0.5, 0.25, 0.5 over targets 1, 1, 0.75
    np.testing.assert_array_equal(steps, [20.0, 30.0, 40.0])
    np.testing.assert_allclose(ratio, [0.5, 0.25, 0.5 / 0.75])
    steps, ratio = out["free"]
    # windows ending at 20 (mean target 0: dropped), 30 (0.15), 40, 50 (0.3): standing, ratio 0
    np.testing.assert_array_equal(steps, [30.0, 40.0, 50.0])
    np.testing.assert_array_equal(ratio, [0.0, 0.0, 0.0])
    steps, ratio = style_speed_ratios(METRICS, ("pace",))["pace"]  # window 1: each line alone
    np.testing.assert_allclose(ratio, [0.5, 0.5, 0.0, 2.0])


def test_image_is_written_with_a_line_per_style(tmp_path):
    import matplotlib.image

    fig = style_speed_figure(METRICS, ("pace", "trot", "free"), "gaits", window=2)
    labels = [ln.get_label() for ln in fig.axes[0].get_lines() if not ln.get_label().startswith("_")]
    assert labels == ["pace", "free"]  # and the unlabelled guides at 1 and 1 +- 15%

    path = save_style_speed_image(tmp_path / "deep" / "speeds.png", METRICS, ("pace", "free"), "gaits", window=2)
    img = matplotlib.image.imread(path)
    assert img.shape[:2] == (360, 650)  # 6.5 x 3.6 inches at 100 dpi
