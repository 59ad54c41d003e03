"""``ampkit sweep style-weight`` trains one run per weight and shows the trade-off."""

import json

import pytest

from ampkit.cli import main


def test_sweep_extremes_show_the_trade_off(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert (
        main(["sweep", "style-weight", "--values", "0.0,1.0", "--steps", "40000", "-o", str(out), "--no-progress"]) == 0
    )
    rows = json.loads((out / "sweep.json").read_text())
    assert [r["w_style"] for r in rows] == [0.0, 1.0] and [r["w_task"] for r in rows] == [1.0, 0.0]
    task_only, style_only = rows
    # All style: most faithful, but the goals are ignored; all task: the reverse.
    assert style_only["style_distance"] < 0.5 * task_only["style_distance"]
    assert task_only["task_return"] > 2 * style_only["task_return"]
    assert (out / "sweep.png").stat().st_size > 10_000 and "| w_style |" in (out / "sweep.md").read_text()
    assert (out / "w0.00" / "checkpoint.pt").is_file() and (out / "w1.00" / "checkpoint.pt").is_file()
    assert "sweep.png" in capsys.readouterr().out


@pytest.mark.parametrize("values, msg", [("0.5,x", "comma-separated numbers"), ("1.5", r"must lie in \[0, 1\]")])
def test_sweep_rejects_bad_values(tmp_path, capsys, values, msg):
    import re

    assert main(["sweep", "style-weight", "--values", values, "-o", str(tmp_path), "--no-progress"]) == 2
    assert re.search(msg, capsys.readouterr().err)


def test_sweep_on_a_robot_reports_pose_error_and_safety_terms(tmp_path):
    import math

    from ampkit.train.sweep import run_sweep, write_sweep

    rows = run_sweep("quadruped-robust", [0.45], steps=4096, seed=0, out_dir=tmp_path, progress=False)
    (row,) = rows
    assert math.isfinite(row["pose_error_dtw"]) and 0.0 < row["pose_error_dtw"] < 2.0  # metres, untrained
    assert row["safety/torque"] > 0.0 and row["safety/reward"] < 0.0
    write_sweep(rows, tmp_path)
    head = (tmp_path / "sweep.md").read_text().splitlines()[0]
    assert "pose_error_dtw" in head and "safety/torque" in head and "safety/foot_impact" in head
