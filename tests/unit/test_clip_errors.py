"""Bad clip files give errors that name the file, the frame and the field; nothing partial comes back."""

import json

import numpy as np
import pytest

from ampkit.errors import MotionDataError
from ampkit.motion.clip import load_clip, resolve_clip


@pytest.fixture
def walk_doc():
    return json.loads(resolve_clip("humanoid3d_walk").read_text())


def write(tmp_path, doc, name="clip.txt"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def test_missing_file(tmp_path):
    with pytest.raises(MotionDataError, match="no such file"):
        load_clip(tmp_path / "nope.txt")


def test_malformed_json(tmp_path):
    p = write(tmp_path, '{"Loop": "wrap", "Frames": [[0.1, 0.2,')
    with pytest.raises(MotionDataError, match=r"clip\.txt: malformed JSON.*line 1"):
        load_clip(p)


def test_missing_frames_field(tmp_path):
    with pytest.raises(MotionDataError, match="field 'Frames'"):
        load_clip(write(tmp_path, {"Loop": "wrap"}))


def test_wrong_number_of_values(tmp_path, walk_doc):
    walk_doc["Frames"][3] = walk_doc["Frames"][3][:-2]
    with pytest.raises(MotionDataError, match=r"clip\.txt: frame 3: expected 44 values .* got 42"):
        load_clip(write(tmp_path, walk_doc), "humanoid")


def test_nan_names_frame_and_field(tmp_path, walk_doc):
    walk_doc["Frames"][5][26] = float("nan")  # inside the right shoulder's quaternion [25:29]
    text = json.dumps(walk_doc).replace("NaN", "NaN")
    with pytest.raises(MotionDataError, match=r"frame 5: field joint 'right_shoulder' is not finite"):
        load_clip(write(tmp_path, text))


def test_infinite_root_position(tmp_path, walk_doc):
    walk_doc["Frames"][0][2] = float("inf")
    with pytest.raises(MotionDataError, match=r"frame 0: field root position is not finite"):
        load_clip(write(tmp_path, walk_doc))


def test_non_unit_quaternion(tmp_path, walk_doc):
    walk_doc["Frames"][7][16:20] = [0.0, 0.0, 0.0, 0.0]  # right hip
    with pytest.raises(MotionDataError, match=r"frame 7: field joint 'right_hip' has quaternion norm 0.0000"):
        load_clip(write(tmp_path, walk_doc))


def test_slightly_off_quaternions_are_renormalised(tmp_path, walk_doc):
    walk_doc["Frames"][2][4:8] = [v * 1.01 for v in walk_doc["Frames"][2][4:8]]
    clip = load_clip(write(tmp_path, walk_doc))
    np.testing.assert_allclose(np.linalg.norm(clip.root_rot, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("dt", [0.0, -0.03])
def test_bad_durations(tmp_path, walk_doc, dt):
    walk_doc["Frames"][4][0] = dt
    with pytest.raises(MotionDataError, match=r"frame 4: field duration .* needs > 0"):
        load_clip(write(tmp_path, walk_doc))


def test_unknown_loop_mode(tmp_path, walk_doc):
    walk_doc["Loop"] = "forever"
    with pytest.raises(MotionDataError, match="field 'Loop'"):
        load_clip(write(tmp_path, walk_doc))


def test_frame_width_matching_no_character(tmp_path):
    with pytest.raises(MotionDataError, match="no character matches"):
        load_clip(write(tmp_path, {"Loop": "none", "Frames": [[0.1] * 9, [0.1] * 9]}))


def test_every_shipped_clip_loads():
    from ampkit.motion.clip import shipped_clips

    clips = {n: load_clip(n) for n in shipped_clips()}
    assert len(clips) == 16
    humanoid = [c for c in clips.values() if c.character.name == "humanoid"]
    assert len(humanoid) == 15 and abs(sum(c.duration for c in humanoid) - 33.565) < 0.01  # DESIGN: 33.6 s
    assert abs(clips["humanoid3d_walk"].duration - 1.2666) < 1e-3 and abs(clips["humanoid3d_run"].duration - 0.8) < 1e-3
    assert clips["laikago_walk"].num_dof == 12 and clips["humanoid3d_walk"].num_dof == 28
    assert clips["humanoid3d_kick"].loop is False and clips["humanoid3d_walk"].loop is True
    # Standing height of the walk's root: about 0.85 m, z-up.
    assert 0.8 < clips["humanoid3d_walk"].root_pos[0, 2] < 0.9
