"""`ampkit motion export --plant`: a skating dog clip's planted feet stop drifting, and physics follows it further."""

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from ampkit.cli import main
from ampkit.envs import make_env
from ampkit.eval.stance import stance_drift
from ampkit.motion.clip import load_clip

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import pd_playback  # noqa: E402

TOES = ["toeFR", "toeFL", "toeRR", "toeRL"]


def _drift(z):
    names = list(z["body_names"])
    return stance_drift(z["body_pos"][:, [names.index(t) for t in TOES]], z["root_pos"], 1 / 60, 0.25)


def _playback_ratio(path):
    env = make_env("quadruped-imitate", 16, 0, threads=1, clips=(str(path),), early_termination=(False,),
                   rsi_prob=1.0)  # fmt: skip
    times = torch.arange(16, dtype=torch.float64) * (float(env.lib.clip_duration[0]) / 16)
    k = round(0.5 / env.dt)
    return pd_playback.summary(pd_playback.playback(env, times, k, 0), k)


def test_plant_stops_the_dog_pace_drift_and_the_body_follows_it(tmp_path, capsys):
    raw, planted = tmp_path / "raw.npz", tmp_path / "planted.npz"
    assert main(["motion", "export", "dog_pace", "--fps", "60", "-o", str(raw)]) == 0
    assert main(["motion", "export", "dog_pace", "--fps", "60", "--plant", "0.25", "-o", str(planted)]) == 0
    assert "planted (--plant 0.25): the root now travels 0.83" in capsys.readouterr().out
    a, b = np.load(raw), np.load(planted)
    before, after = _drift(a), _drift(b)
    assert before["foot_speed"] > 0.2  # the clip's toes slide forward in stance (0.24-0.25 m/s, two samplings)
    assert abs(after["foot_speed"]) < 0.02  # measured -0.012
    # what the correction takes out is what the feet drifted: the new speed is the implied one, within 5%
    assert after["root_speed"] == pytest.approx(before["root_speed"] * before["implied_ratio"], rel=0.05)
    # legs, heights and rotations untouched; only horizontal positions (and the root's velocity) move
    for k in ("dof_pos", "root_rot", "body_rot"):
        assert np.array_equal(a[k], b[k])
    assert np.array_equal(a["body_pos"][..., 2], b["body_pos"][..., 2]) and np.all(b["root_pos"][0] == a["root_pos"][0])
    assert load_clip(planted).loop  # still a looping clip
    # open-loop PD playback (benchmarks/pd_playback.py): 0.79 of the raw clip's travel in 0.5 s, 0.95 of the planted
    r, p = _playback_ratio(raw), _playback_ratio(planted)
    assert r["fallen"] == p["fallen"] == 0.0
    assert r["travel_ratio"] < 0.85 and p["travel_ratio"] > 0.9


def test_plant_outside_its_range_is_refused(tmp_path, capsys):
    assert main(["motion", "export", "dog_pace", "-o", str(tmp_path / "x.npz"), "--plant", "0.7"]) == 2
    assert "--plant 0.7: give the landing fraction of a foot's height range, in (0, 0.5)" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()
