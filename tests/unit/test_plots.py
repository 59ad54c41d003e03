"""Learning curves: reading metrics.jsonl (resumes, cut lines, bad input), grouping, the plotted numbers, the PNG."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ampkit.errors import ConfigError
from ampkit.eval.plots import group_fields, learning_curve_figure, plot_learning_curves, read_metrics


def _write(path: Path, rows: list[dict], tail: str = "") -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + tail)


def test_read_metrics_columns_and_gaps(tmp_path: Path) -> None:
    f = tmp_path / "metrics.jsonl"
    rows = [
        {"step": 100, "reward/task": 0.1, "disc/acc_real": 0.6, "note": "warmup"},
        {"step": 200, "reward/task": 0.3, "eval/pose_error_dtw": 0.25},
        {"step": 300, "reward/task": 0.5, "disc/acc_real": 0.7, "flag": True},
    ]
    _write(f, rows, tail='{"step": 400, "reward/ta')  # killed while writing the last line
    m = read_metrics(f)
    assert set(m) == {"step", "reward/task", "disc/acc_real", "eval/pose_error_dtw"}  # strings and bools dropped
    np.testing.assert_array_equal(m["step"], [100, 200, 300])
    np.testing.assert_array_equal(m["reward/task"], [0.1, 0.3, 0.5])
    assert m["disc/acc_real"][0] == 0.6 and math.isnan(m["disc/acc_real"][1]) and m["disc/acc_real"][2] == 0.7


def test_read_metrics_after_resume_keeps_each_step_once(tmp_path: Path) -> None:
    f = tmp_path / "metrics.jsonl"
    # Logged to 400, checkpoint at 200, resumed: 300 and 400 are logged again with new values.
    steps, vals = [100, 200, 300, 400, 300, 400, 500], [1, 2, 3, 4, 30, 40, 50]
    _write(f, [{"step": s, "x": v} for s, v in zip(steps, vals, strict=True)])
    m = read_metrics(f)
    np.testing.assert_array_equal(m["step"], [100, 200, 300, 400, 500])
    np.testing.assert_array_equal(m["x"], [1, 2, 30, 40, 50])


def test_read_metrics_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no metrics file"):
        read_metrics(tmp_path / "missing.jsonl")
    f = tmp_path / "m.jsonl"
    f.write_text('{"step": 1, "x": 2}\nnot json\n{"step": 3, "x": 4}\n')
    with pytest.raises(ConfigError, match=r"m.jsonl:2: not a JSON object"):
        read_metrics(f)
    f.write_text('{"x": 2}\n')
    with pytest.raises(ConfigError, match=r'm.jsonl:1: each line needs a numeric "step"'):
        read_metrics(f)
    f.write_text("\n")
    with pytest.raises(ConfigError, match="no metrics rows"):
        read_metrics(f)


def test_group_fields() -> None:
    fields = ["reward/task", "reward/style", "disc/acc_real", "disc/acc_fake", "disc/loss", "eval/pose_error_dtw",
              "eval/style_distance", "episode/length", "ppo/approx_kl", "task_reward", "disc_acc_fake", "fall_rate",
              "pose_error_dtw", "perf/steps_per_s", "lr"]  # fmt: skip
    groups = {title: members for title, _, members in group_fields(fields)}
    assert groups == {
        "rewards": ["reward/task", "reward/style", "task_reward"],
        "discriminator accuracy": ["disc/acc_real", "disc/acc_fake", "disc_acc_fake"],
        "pose error (DTW)": ["eval/pose_error_dtw", "pose_error_dtw"],
        "style distance (Fréchet)": ["eval/style_distance"],
        "episodes": ["episode/length", "fall_rate"],
        "disc": ["disc/loss"],
        "ppo": ["ppo/approx_kl"],
        "perf": ["perf/steps_per_s"],
        "other": ["lr"],
    }
    assert list(groups)[:3] == ["rewards", "discriminator accuracy", "pose error (DTW)"]


def test_figure_plots_the_numbers() -> None:
    import matplotlib.pyplot as plt

    m = {
        "step": np.array([10.0, 20.0, 30.0]),
        "reward/style": np.array([0.2, 0.4, 0.6]),
        "disc/acc_real": np.array([0.9, np.nan, 0.7]),
        "eval/pose_error_dtw": np.array([np.nan, 0.3, 0.2]),
    }
    fig = learning_curve_figure(m)
    axes = [a for a in fig.axes if a.get_visible()]
    assert [a.get_title() for a in axes] == ["rewards", "discriminator accuracy", "pose error (DTW)"]
    (style,) = axes[0].get_lines()
    np.testing.assert_array_equal(style.get_xdata(), [10, 20, 30])
    np.testing.assert_array_equal(style.get_ydata(), [0.2, 0.4, 0.6])
    acc = [ln for ln in axes[1].get_lines() if ln.get_label() == "disc/acc_real"][0]
    np.testing.assert_array_equal(acc.get_xdata(), [10, 30])  # the gap is skipped, not drawn as zero
    assert axes[1].get_ylim() == (-0.02, 1.02)
    np.testing.assert_array_equal(axes[2].get_lines()[0].get_ydata(), [0.3, 0.2])
    plt.close(fig)


def test_plot_learning_curves_writes_png(tmp_path: Path) -> None:
    from PIL import Image

    rng = np.random.default_rng(0)
    rows = [
        {"step": 512 * i, "reward/task": float(rng.random()), "reward/style": 0.5 + 0.01 * i,
         "disc/acc_real": 0.8, "disc/acc_fake": 0.7, "eval/pose_error_dtw": 0.3 - 0.005 * i, "ppo/approx_kl": 0.01}
        for i in range(1, 41)
    ]  # fmt: skip
    _write(tmp_path / "metrics.jsonl", rows)
    out = plot_learning_curves(tmp_path)
    assert out == tmp_path / "learning_curves.png"
    with Image.open(out) as im:
        assert im.size == (1200, 640)  # 2 columns x 2 rows of (6 x 3.2) inches at 100 dpi
        px = np.asarray(im.convert("RGB")).astype(int)
    assert px.std() > 10  # lines and text, not a blank canvas
    with pytest.raises(ConfigError, match="no metrics file"):
        plot_learning_curves(tmp_path / "nothing")


def test_summary_line_shows_multi_style_disc_accuracy_as_mean_over_styles():
    from ampkit.train.logging import summary_line

    stats = {"disc/style0/acc_real": 0.9, "disc/style1/acc_real": 0.7, "disc/style0/acc_fake": 0.6,
             "disc/style1/acc_fake": 0.4, "perf/steps_per_s": 100.0}  # fmt: skip
    line = summary_line(stats)
    assert "disc acc real 0.80 fake 0.50" in line
    assert "disc acc real 0.95" in summary_line({"disc/acc_real": 0.95, "disc/style0/acc_real": 0.1})
