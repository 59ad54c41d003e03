"""ampkit.eval.latency_plot: the switch-latency CDFs, on hand latencies."""

import numpy as np

from ampkit.eval.latency_plot import into, latency_cdf, latency_figure, save_latency_image

INF = float("inf")


def test_the_cdf_counts_never_recognised_switches_in_the_total_only():
    v, share = latency_cdf([0.5, INF, 0.2, 0.2])
    np.testing.assert_array_equal(v, [0.2, 0.2, 0.5])
    np.testing.assert_array_equal(share, [0.25, 0.5, 0.75])  # ends at 3 of 4: one never recognised
    v, share = latency_cdf([INF, INF])
    assert v.size == 0 and share.size == 0


def test_switches_pool_by_the_style_switched_into():
    assert into({"a->b": [1.0], "c->b": [2.0, INF], "b->a": [0.5]}) == {"b": [1.0, 2.0, INF], "a": [0.5]}


def test_the_figure_draws_one_step_curve_per_target_to_the_horizon(tmp_path):
    import matplotlib.pyplot as plt

    fig = latency_figure({"walk->run": [0.4, INF], "jump->run": [1.2, 0.4], "run->walk": [INF]}, 3.0, "t")
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("into")}
    assert set(lines) == {"into run (4 switches)", "into walk (1 switches)"}
    run = lines["into run (4 switches)"]
    np.testing.assert_array_equal(run.get_xdata(), [0.0, 0.4, 0.4, 1.2, 3.0])
    np.testing.assert_array_equal(run.get_ydata(), [0.0, 0.25, 0.5, 0.75, 0.75])  # one of four never
    walk = lines["into walk (1 switches)"]
    np.testing.assert_array_equal(walk.get_xdata(), [0.0, 3.0])
    np.testing.assert_array_equal(walk.get_ydata(), [0.0, 0.0])  # never recognised: flat at 0
    plt.close(fig)
    path = save_latency_image(tmp_path / "x" / "lat.png", {"a->b": [0.1]}, 3.0, "t")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
