import json
import math

import pytest
from PIL import Image

from ampkit.cli import main


@pytest.mark.slow  # a 1-2 minute training of three lifters; the priors and AMPLoss have their own unit tests
def test_pose_demo_quick_json_and_plot(tmp_path, capsys):
    png = tmp_path / "demo.png"
    assert main(["pose-demo", "--quick", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(out) == {"supervised", "holistic", "per_joint"}
    for m in out.values():
        assert set(m) >= {"mpjpe", "pa_mpjpe", "accel_error"}
        assert all(math.isfinite(v) and v > 0 for v in m.values())
        # Metres: errors of a trained lifter are centimetres to decimetres, well below a body size,
        # PA alignment can only reduce the error.
        assert 0.01 < m["pa_mpjpe"] <= m["mpjpe"] < 0.6
    with Image.open(png) as img:
        assert img.size == (900, 380)
        # Not a blank image: bars and traces were drawn.
        assert len(img.getcolors(maxcolors=100000) or []) > 5


def test_pose_demo_bad_threads_is_a_clean_error(capsys):
    assert main(["pose-demo", "--threads", "0"]) == 2
    assert "--threads" in capsys.readouterr().err
