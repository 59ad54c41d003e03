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
