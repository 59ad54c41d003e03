"""motion_imitation's Laikago clips, read out of its source archive: counts, rates and conventions against pybullet.

The clips' raw text is read here with tarfile and regular expressions, independently of
``ampkit.motion.formats.dog_json``; forward kinematics is checked against pybullet set up the way
motion_imitation plays a reference pose. The tests that need the archive skip without it.
"""

import io
import json
import re
import tarfile

import numpy as np
import pybullet as p
import pybullet_data
import pytest
import torch

from ampkit import rotations as R
from ampkit.characters import LAIKAGO
from ampkit.cli import main
from ampkit.errors import MotionDataError
from ampkit.motion.clip import load_clip
from ampkit.motion.formats import dog_json
from ampkit.motion.skeleton import skeleton_from_urdf

#: Frames per clip, counted once by hand from the files (one frame per line of the "Frames" list).
FRAMES = {
    "dog_backwards_pace": 39,
    "dog_backwards_trot": 33,
    "dog_pace": 39,
    "dog_spin": 46,
    "dog_trot": 33,
    "hopturn": 91,
    "inplace_steps": 208,
    "runningman": 161,
    "sidesteps": 146,
    "turn": 111,
}
#: The URDF motion_imitation's Laikago loads (motion_imitation/robots/laikago.py).
MI_URDF = "laikago/laikago_toes_limits.urdf"


@pytest.fixture(scope="module")
def raw_texts():
    """``{clip name: file text}`` straight from the archive (skips, with the fix, when it is missing)."""
    archive = dog_json.archive_path()
    if not archive.is_file():
        pytest.skip(dog_json.missing_message(archive))
    out = {}
    with tarfile.open(archive, "r:gz") as tf:
        for m in tf.getmembers():
            hit = re.fullmatch(r"[^/]+/motion_imitation/data/motions/(\w+)\.txt", m.name)
            if hit:
                out[hit.group(1)] = tf.extractfile(m).read().decode()
    return out


@pytest.fixture(scope="module")
def clips(raw_texts):
    return {name: load_clip(name) for name in raw_texts}


@pytest.fixture(scope="module")
def client():
    cid = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
    yield cid
    p.disconnect(cid)


def test_ten_clips_with_their_frame_counts(raw_texts, clips):
    assert sorted(raw_texts) == sorted(FRAMES) == sorted(dog_json.CLIP_NAMES)
    for name, text in raw_texts.items():
        body = text[text.index('"Frames"') :]
        lines = re.findall(r"^\s*\[\s*-?\d", body, flags=re.M)  # each frame is one line that opens with "[number"
        assert len(lines) == FRAMES[name] == clips[name].num_frames, name
        assert clips[name].character is LAIKAGO and clips[name].num_dof == 12
        assert clips[name].loop == (re.search(r'"LoopMode":\s*"(\w+)"', text).group(1) == "Wrap")
        first = json.loads(text)["Frames"][0]
        assert first[0] == first[1] == 0.0  # motion_imitation moves x, y of frame 0 to 0: nothing to move here


def test_frame_time_is_the_files_frame_duration(raw_texts, clips):
    for name, text in raw_texts.items():
        fd = float(re.search(r'"FrameDuration":\s*([0-9.eE+-]+)', text).group(1))
        np.testing.assert_array_equal(clips[name].frame_dt, fd)
        if name.startswith("dog_"):  # the dog mocap: 60 Hz (stored as 0.01667 s)
            assert fd == 0.01667 and abs(clips[name].fps - 60.0) < 0.02, (name, clips[name].fps)
    # The others are not 60 Hz: 24 Hz, and inplace_steps 1 / 0.03 s.
    assert abs(clips["hopturn"].fps - 24.0) < 1e-9 and abs(clips["inplace_steps"].fps - 100 / 3) < 1e-9


def test_quaternions_are_unit_and_the_robot_stands_upright(clips):
    for name, c in clips.items():
        np.testing.assert_allclose(np.linalg.norm(c.root_rot, axis=1), 1.0, atol=1e-12)
        canonical = R.quat_mul(c.root_rot, np.broadcast_to(LAIKAGO.heading_offset, c.root_rot.shape))
        up = R.quat_rotate(canonical, np.broadcast_to([0.0, 0.0, 1.0], c.root_pos.shape))
        assert up[0, 2] > np.cos(np.radians(5)), (name, up[0])  # first frame: within 5 degrees of world z
        # Measured: no frame of any clip tilts more than 11.1 degrees (read as w-first, turn flips over).
        assert up[:, 2].min() > np.cos(np.radians(15)), (name, np.degrees(np.arccos(up[:, 2].min())))
    # Heading: the paces and trots face +x; the forward ones move along it, the backward ones against it.
    for name in ("dog_pace", "dog_trot", "dog_backwards_pace", "dog_backwards_trot"):
        c = clips[name]
        fwd = R.quat_rotate(R.quat_mul(c.root_rot[0], np.asarray(LAIKAGO.heading_offset)), np.array([1.0, 0, 0]))
        assert fwd[0] > 0.95, (name, fwd)
        dx = c.root_pos[-1, 0] - c.root_pos[0, 0]
        assert (dx > 0.5) if "backwards" not in name else (dx < -0.5), (name, dx)


def test_joint_angles_are_urdf_angles_within_the_limits_and_the_toes_on_the_floor(clips):
    # The identity mapping (dog_json.HINGE_SIGN/HINGE_OFFSET): the angles stay inside the limits of the
    # URDF motion_imitation uses, and the toes touch the floor. With laikago_walk.txt's sign and offset,
    # neither holds (1 to 12 % of the angles out of the limits, toes 6 to 8 cm under the floor).
    limits = skeleton_from_urdf(pybullet_data.getDataPath() + "/" + MI_URDF, root=LAIKAGO.root_link)
    skel = LAIKAGO.skeleton()
    assert limits.dof_joint_names == skel.dof_joint_names
    toes = [skel.body_index(n) for n in LAIKAGO.key_bodies]
    for name, c in clips.items():
        out = (c.dof_pos < limits.dof_lower - 1e-9) | (c.dof_pos > limits.dof_upper + 1e-9)
        if name == "runningman":  # measured: 6 single-frame front-knee spikes in the file, up to 0.51 rad past 0
            front_knees = [skel.dof_joint_names.index(f"{leg}_lower_leg_2_upper_leg_joint") for leg in ("FR", "FL")]
            assert out.sum() == 6 and out[:, front_knees].sum() == 6 and c.dof_pos[out].max() < 0.51
        else:
            assert not out.any(), (name, int(out.sum()))
        bp, _ = skel.forward_kinematics(torch.tensor(c.root_pos), torch.tensor(c.root_rot), torch.tensor(c.dof_pos))
        lowest = bp[:, toes, 2].min(dim=1).values.numpy()  # [T] lowest toe origin (toe spheres: 3 cm radius)
        assert lowest.min() > 0.005 and 0.015 < np.median(lowest) < 0.035, (name, lowest.min(), np.median(lowest))


def mi_reference_pose(cid, body, frame):
    """Set ``frame`` (19 raw numbers) on ``body`` as motion_imitation sets a reference pose.

    Its motion loader normalises the root quaternion (and moves the first frame's x, y to 0, where
    these clips start already); its imitation task puts frame[0:3] and frame[3:7] through
    resetBasePositionAndOrientation (pybullet's x, y, z, w) and gives each joint with a position
    index ``qIndex`` the frame value at ``qIndex`` via resetJointStateMultiDof: no joint direction or
    offset on this path (those map motor commands in its robot class).
    """
    q = np.asarray(frame[3:7]) / np.linalg.norm(frame[3:7])
    p.resetBasePositionAndOrientation(body, frame[0:3], q.tolist(), physicsClientId=cid)
    for j in range(p.getNumJoints(body, physicsClientId=cid)):
        q = p.getJointInfo(body, j, physicsClientId=cid)[3]
        if q >= 0:
            p.resetJointStateMultiDof(body, j, [frame[q]], physicsClientId=cid)


@pytest.mark.parametrize("name", ["dog_pace", "dog_spin"])
def test_forward_kinematics_matches_pybullet(client, raw_texts, clips, name):
    frames = json.load(io.StringIO(raw_texts[name]))["Frames"]
    body = p.loadURDF(MI_URDF, useFixedBase=True, physicsClientId=client)
    c = clips[name]
    skel = LAIKAGO.skeleton()
    bp, _ = skel.forward_kinematics(torch.tensor(c.root_pos), torch.tensor(c.root_rot), torch.tensor(c.dof_pos))
    link_of = {p.getJointInfo(body, j, physicsClientId=client)[12].decode(): j for j in range(16)}
    worst_toe, worst_link = 0.0, 0.0
    for i in range(0, len(frames), 7):
        mi_reference_pose(client, body, frames[i])
        for b, link in enumerate(skel.body_names[1:], start=1):  # the base's pybullet position is its COM
            pb = np.array(p.getLinkState(body, link_of[link], computeForwardKinematics=True, physicsClientId=client)[4])
            err = float(np.abs(bp[i, b].numpy() - pb).max())
            worst_link = max(worst_link, err)
            if link.startswith("toe"):
                worst_toe = max(worst_toe, err)
    p.removeBody(body, physicsClientId=client)
    print(f"{name}: worst toe error {worst_toe * 1000:.2e} mm, worst link error {worst_link * 1000:.2e} mm")
    # Measured: 6e-8 m (4e-6 m if pybullet gets the file's quaternions, whose norms are off by up to 1e-5, as they are).
    assert worst_toe < 1e-4 and worst_link < 1e-4, (name, worst_toe, worst_link)


def test_cli_lists_and_describes_them(raw_texts, capsys):
    assert main(["motion", "list"]) == 0
    out = capsys.readouterr().out
    assert "laikago_walk" in out and "dog_trot" in out and "inplace_steps" in out and "not listed" not in out
    assert main(["motion", "info", "dog_trot", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["frames"] == 33 and info["character"] == "laikago" and info["loop"] == "wrap"
    assert info["source"].endswith("motion_imitation/data/motions/dog_trot.txt")


def test_info_gives_the_files_root_speed_and_flags_the_skating_stance(raw_texts, capsys, tmp_path):
    text = raw_texts["dog_trot"]
    frames = np.array(json.loads(text)["Frames"])
    fd = float(re.search(r'"FrameDuration":\s*([0-9.eE+-]+)', text).group(1))
    speed = np.linalg.norm(frames[-1, :2] - frames[0, :2]) / ((len(frames) - 1) * fd)  # one loop's net travel
    assert main(["motion", "info", "dog_trot", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["speed"] == pytest.approx(speed, rel=0.01)  # 1.756 m/s
    # The toes slide forward in stance (measured +0.234 m/s, implied 0.865). Physics agrees: open-loop PD playback
    # on the Laikago covers 0.84 of the clip's travel in 0.5 s (benchmarks/pd_playback.py, RESULTS 2026-12-23).
    assert info["stance"]["foot_speed"] > 0.15 and info["stance"]["implied_ratio"] < 0.9
    assert main(["motion", "info", "dog_trot"]) == 0
    out = capsys.readouterr().out
    assert "the clip skates" in out and "ampkit motion export dog_trot --fps 60 --plant 0.25" in out
    slow = tmp_path / "trot30.npz"  # the hint gives a clip's own rate
    assert main(["motion", "export", "dog_trot", "--fps", "30", "-o", str(slow)]) == 0
    capsys.readouterr()
    assert main(["motion", "info", str(slow)]) == 0
    assert f"ampkit motion export {slow} --fps 30 --plant 0.25" in capsys.readouterr().out
    assert main(["motion", "info", "dog_spin", "--json"]) == 0  # turns on the spot: no travel direction
    assert json.loads(capsys.readouterr().out)["stance"] is None


def test_missing_archive_says_what_is_missing_and_the_fix(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(dog_json.ENV_VAR, str(tmp_path / "nowhere.tar.gz"))
    with pytest.raises(MotionDataError, match=r"dog_trot: .*nowhere\.tar\.gz, which does not exist.*pip download"):
        load_clip("dog_trot")
    assert main(["motion", "list"]) == 0  # the pybullet clips still list; the dog clips are reported missing
    out = capsys.readouterr().out
    assert "laikago_walk" in out and "not listed: dog_backwards_pace" in out and "nowhere.tar.gz" in out
    monkeypatch.delenv(dog_json.ENV_VAR)
    monkeypatch.setattr(dog_json, "default_archive", lambda: tmp_path / "venv_share.tar.gz")
    with pytest.raises(MotionDataError, match=r"make setup"):
        load_clip("turn")


def test_damaged_archive_and_bad_frames_name_the_file_frame_and_field(tmp_path, monkeypatch):
    junk = tmp_path / "junk.tar.gz"
    junk.write_bytes(b"\x1f\x8b not really gzip")
    monkeypatch.setenv(dog_json.ENV_VAR, str(junk))
    with pytest.raises(MotionDataError, match=r"junk\.tar\.gz: not a readable \.tar\.gz archive"):
        load_clip("dog_pace")
    frame = [0.0, 0.0, 0.4, 0.5, 0.5, 0.5, 0.5] + [0.0] * 12
    bad = [frame, frame[:7] + [0.0] * 3 + ["x"] + [0.0] * 8]  # column 10: the 4th joint
    doc = {"LoopMode": "Wrap", "FrameDuration": 0.01667, "Frames": bad}
    archive = tmp_path / "small.tar.gz"
    with tarfile.open(archive, "w:gz") as tf:
        data = json.dumps(doc).encode()
        info = tarfile.TarInfo("pkg/motion_imitation/data/motions/dog_pace.txt")
        info.size = len(data)
        tf.addfile(info, io.BytesIO(data))
    monkeypatch.setenv(dog_json.ENV_VAR, str(archive))
    with pytest.raises(
        MotionDataError,
        match=r"small\.tar\.gz/pkg/motion_imitation/data/motions/dog_pace\.txt: frame 1: "
        r"field joint 'FL_hip_motor_2_chassis_joint' is not a number",
    ):
        load_clip("dog_pace")
    with pytest.raises(MotionDataError, match=r"holds no clip 'turn' \(it holds: dog_pace\)"):
        load_clip("turn")
