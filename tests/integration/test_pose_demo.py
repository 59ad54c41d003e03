import json
import math

import pytest
from PIL import Image

from ampkit.cli import main
from ampkit.structured import lifting
from ampkit.structured.lifting import PoseDemoConfig, run_pose_demo


@pytest.mark.slow  # a 1-2 minute training of three lifters; the priors and AMPLoss have their own unit tests
def test_pose_demo_quick_json_and_plot(tmp_path, capsys):
    png = tmp_path / "demo.png"
    assert main(["pose-demo", "--quick", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(out) == {"supervised", "holistic", "per_joint"}
    for m in out.values():
        assert set(m) >= {"mpjpe", "pa_mpjpe", "accel_error"}
        assert all(math.isfinite(v) and v > 0 for v in m.values())
        assert m["pa_mpjpe"] <= m["mpjpe"]  # on these averages; Procrustes minimises squared error, not MPJPE
    sup, hol, pj = out["supervised"], out["holistic"], out["per_joint"]
    # Seed 0 measured: per_joint accel error 0.80x the supervised one at 1.00x its PA-MPJPE; the holistic
    # prior (no feature regulariser) pulls the poses towards the prior clips: PA-MPJPE 2.1x.
    assert pj["accel_error"] < 0.9 * sup["accel_error"] and pj["pa_mpjpe"] <= 1.05 * sup["pa_mpjpe"]
    assert hol["pa_mpjpe"] > 1.5 * pj["pa_mpjpe"]
    with Image.open(png) as img:
        assert img.size == (900, 380)
        # Not a blank image: bars and traces were drawn.
        assert len(img.getcolors(maxcolors=100000) or []) > 5


#: A budget for the default suite (about 10 s): the pipeline of ``pose-demo`` with a narrower lifter and fewer steps.
SMALL = {"train_windows": 1024, "prior_windows": 1024, "test_windows": 128, "pretrain_steps": 200,
         "finetune_steps": 60, "prior_warmup_steps": 20, "width": 64}  # fmt: skip


def test_per_joint_prior_smooths_the_lifter_at_the_same_pa_mpjpe(monkeypatch):
    """The demo's claim (benchmarks/RESULTS.md): per-joint priors lower the acceleration error, PA-MPJPE at most +5%."""
    monkeypatch.setattr(lifting, "VARIANTS", ("supervised", "per_joint"))  # the holistic prior: the slow test above
    m = run_pose_demo(PoseDemoConfig(seed=0, **SMALL))["metrics"]
    sup, pj = m["supervised"], m["per_joint"]
    # Measured accel error per_joint / supervised: 0.85 (seeds 0-3: 0.84-0.87); PA-MPJPE 0.99 (0.99-1.00).
    assert pj["accel_error"] < 0.92 * sup["accel_error"]
    assert pj["pa_mpjpe"] <= 1.05 * sup["pa_mpjpe"]
    assert sup["pa_mpjpe"] <= sup["mpjpe"] and pj["pa_mpjpe"] <= pj["mpjpe"]


def test_pose_demo_bad_threads_is_a_clean_error(capsys):
    assert main(["pose-demo", "--threads", "0"]) == 2
    assert "--threads" in capsys.readouterr().err


def test_a_plot_name_pil_cannot_write_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    # `--plot results.pgn` trained for minutes, then PIL's "unknown file extension" was a traceback
    import ampkit.structured.commands as cmd

    monkeypatch.setattr(cmd, "run_pose_demo", lambda *a, **k: pytest.fail("the run started"))
    for name in ("results.pgn", "out"):
        assert main(["pose-demo", "--quick", "--plot", str(tmp_path / name)]) == 2
        assert f"--plot {tmp_path / name}: the plot is a PNG image; give a file name ending in .png" in (
            capsys.readouterr().err
        )
