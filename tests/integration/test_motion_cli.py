"""``ampkit motion ...`` and the .npz round trip: export -> load -> sample reproduces body positions."""

import json

import numpy as np
import pytest
import torch

from ampkit.cli import main
from ampkit.errors import MotionDataError
from ampkit.motion.clip import load_clip
from ampkit.motion.library import MotionLibrary


@pytest.mark.parametrize("clip_name", ["humanoid3d_walk", "humanoid3d_roll", "laikago_walk"])
def test_export_load_sample_round_trip(tmp_path, clip_name, capsys):
    out = tmp_path / "clip.npz"
    assert main(["motion", "export", clip_name, "--fps", "30", "-o", str(out)]) == 0
    z = np.load(out)
    src = load_clip(clip_name)
    assert float(z["fps"]) == 30.0
    assert z["body_pos"].shape[1:] == (src.character.skeleton().num_bodies, 3)
    assert z["body_rot"].shape[-1] == 4 and z["dof_pos"].shape[1] == src.num_dof
    assert list(z["body_names"][:2]) == list(src.character.skeleton().body_names[:2])
    back = load_clip(out)
    lib = MotionLibrary([back], dtype=torch.float64)
    t = torch.arange(back.num_frames, dtype=torch.float64) / 30.0
    if back.loop:
        t = t[:-1]
    s = lib.sample(torch.zeros(len(t), dtype=torch.long), t)
    assert np.abs(s.body_pos.numpy() - z["body_pos"][: len(t)]).max() < 1e-5
    # ... and the source library agrees at the same times.
    s_src = MotionLibrary([src], dtype=torch.float64).sample(torch.zeros(len(t), dtype=torch.long), t)
    assert np.abs(s_src.body_pos.numpy() - s.body_pos.numpy()).max() < 1e-5
    # Stored velocities survive the round trip.
    np.testing.assert_allclose(s.root_lin_vel.numpy(), z["root_lin_vel"][: len(t)], atol=1e-6)


def test_export_covers_the_whole_duration(tmp_path):
    out = tmp_path / "walk.npz"
    main(["motion", "export", "humanoid3d_walk", "--fps", "30", "-o", str(out)])
    # 1.2666 s at 30 fps: frames at 0 .. 38/30, the last at the clip's end (within 1/100 frame).
    assert np.load(out)["root_pos"].shape[0] == 39


def test_motion_info_json(capsys):
    assert main(["motion", "info", "humanoid3d_walk", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["frames"] == 39 and info["dof"] == 28 and info["loop"] == "wrap"
    assert abs(info["fps"] - 30.0) < 0.01 and abs(info["duration"] - 1.2666) < 1e-3
    assert info["joint_names"][:3] == ["chest", "neck", "right_hip"]
    # The walk's feet hold still in stance (measured 0.014 m/s, implied 0.985): a trained walker matches its
    # speed (speed ratio 1.00-1.04 with DTW pose error 0.017-0.025 m, the skill table in benchmarks/RESULTS.md).
    assert info["speed"] == pytest.approx(0.977, abs=0.005)  # the clip's 1.2386 m over 1.2666 s
    assert abs(info["stance"]["foot_speed"]) < 0.05 and info["stance"]["implied_ratio"] > 0.95


def test_motion_info_text_names_speed_and_stance(capsys):
    assert main(["motion", "info", "humanoid3d_walk"]) == 0
    out = capsys.readouterr().out
    assert "speed: 0.977 m/s" in out and "feet that grip keep 0.99 of the clip's speed" in out
    assert "skates" not in out


def test_motion_info_of_exported_npz(tmp_path, capsys):
    out = tmp_path / "run.npz"
    main(["motion", "export", "humanoid3d_run", "--fps", "60", "-o", str(out)])
    capsys.readouterr()
    assert main(["motion", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["fps"] == 60.0 and info["character"] == "humanoid" and info["frames"] == 49


def test_motion_list(capsys):
    assert main(["motion", "list"]) == 0
    out = capsys.readouterr().out
    assert "humanoid3d_walk" in out and "laikago_walk" in out and "0.800" in out


def test_unknown_clip_is_a_clean_error(capsys):
    assert main(["motion", "info", "no_such_clip"]) == 2
    assert "not a shipped clip name" in capsys.readouterr().err


def test_npz_with_a_missing_field_names_it(tmp_path):
    p = tmp_path / "bad.npz"
    np.savez(p, fps=30.0, root_pos=np.zeros((3, 3)))
    with pytest.raises(MotionDataError, match=r"bad\.npz: missing field\(s\) \['root_rot', 'dof_pos', 'joint_names'\]"):
        load_clip(p)


def test_npz_with_a_misshaped_field_names_it(tmp_path):
    out = tmp_path / "w.npz"
    main(["motion", "export", "humanoid3d_walk", "-o", str(out)])
    z = dict(np.load(out))
    z["dof_pos"] = z["dof_pos"][:, :20]
    np.savez(tmp_path / "bad.npz", **z)
    with pytest.raises(MotionDataError, match=r"field 'dof_pos' has shape \(39, 20\); expected \(39, 28\)"):
        load_clip(tmp_path / "bad.npz")
