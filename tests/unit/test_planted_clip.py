"""Planted clips by name (``dog_pace_planted``): the arrays of ``motion export --plant 0.25`` without a file."""

import numpy as np
import pytest

from ampkit.cli import main
from ampkit.errors import ConfigError, MotionDataError
from ampkit.motion.clip import load_clip
from ampkit.motion.formats import dog_json
from ampkit.motion.formats.npz import load_npz
from ampkit.motion.planted import is_planted_name

needs_dogs = pytest.mark.skipif(not dog_json.available_clips()[0], reason=dog_json.available_clips()[1] or "no clips")


def test_planted_names_are_told_from_files_and_other_names():
    assert is_planted_name("dog_pace_planted") and is_planted_name("humanoid3d_walk_planted")
    assert not is_planted_name("_planted")  # no source clip
    assert not is_planted_name("runs/dog_pace_planted") and not is_planted_name("dog_pace_planted.npz")
    assert not is_planted_name("dog_pace")


@needs_dogs
def test_a_planted_name_loads_what_motion_export_plant_writes(tmp_path):
    raw, by_name = load_clip("dog_pace"), load_clip("dog_pace_planted")
    fps = 1.0 / float(raw.frame_dt[0])
    out = tmp_path / "planted.npz"
    assert main(["motion", "export", "dog_pace", "--fps", repr(fps), "--plant", "0.25", "-o", str(out)]) == 0
    exported = load_npz(out)
    assert by_name.name == "dog_pace_planted" and by_name.loop and by_name.character.name == "laikago"
    assert by_name.num_frames == raw.num_frames == exported.num_frames == 39
    for k in ("root_pos", "root_rot", "dof_pos", "root_lin_vel", "root_ang_vel", "dof_vel"):
        np.testing.assert_allclose(getattr(by_name, k), getattr(exported, k), rtol=0, atol=1e-12, err_msg=k)
    # only the root's horizontal path moves: legs, rotations and heights are the clip's own key frames (the
    # last one, sampled at the looping clip's duration, is where the library starts its next cycle: frame 0's)
    np.testing.assert_allclose(by_name.dof_pos[:-1], raw.dof_pos[:-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(by_name.dof_pos[-1], raw.dof_pos[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(by_name.root_pos[:-1, 2], raw.root_pos[:-1, 2], rtol=0, atol=1e-12)
    # net travel over the clip: 1.09 m/s skating, 0.83 m/s planted (0.77 of it, as `motion export` reports)
    travel = [np.linalg.norm(c.root_pos[-1, :2] - c.root_pos[0, :2]) / c.duration for c in (raw, by_name)]
    assert travel[0] == pytest.approx(1.09, abs=0.01) and travel[1] == pytest.approx(0.83, abs=0.01)


@needs_dogs
def test_a_planted_name_with_a_wrong_source_or_character_is_refused():
    with pytest.raises(MotionDataError, match=r"^nope_planted: the clip to plant, nope: no such file"):
        load_clip("nope_planted")
    with pytest.raises(ConfigError, match="dog_pace_planted animates 'laikago', not 'humanoid'"):
        load_clip("dog_pace_planted", "humanoid")
