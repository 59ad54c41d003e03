"""The BVH reader and writer: a hand-computed skeleton, every channel order against scipy, resampling, bad files.

Tolerances: positions from hand values within 1e-9 file units; rotations against scipy within 1e-9
(as |<q, q_ref>| within 1e-9 of 1, or angles within 1e-9 rad); resampled frames within 1e-9.
"""

import itertools

import numpy as np
import pytest
from bvh_samples import TINY  # line numbers matter: the bad-file tests name them
from scipy.spatial.transform import Rotation

from ampkit import rotations as R
from ampkit.errors import MotionDataError
from ampkit.motion.formats import bvh
from ampkit.motion.skeleton_map import resample
from ampkit.rotations import euler_to_quat, quat_to_euler

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]
RNG = np.random.default_rng(0)


def wxyz(r: Rotation) -> np.ndarray:
    return r.as_quat()[..., [3, 0, 1, 2]]


def same_rotation(q: np.ndarray, ref: np.ndarray, tol: float = 1e-9) -> bool:
    return bool((np.abs(np.abs((q * ref).sum(-1)) - 1.0) < tol).all())


def write(tmp_path, text, name="bad.bvh"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_tiny_skeleton_world_positions_by_hand(tmp_path):
    m = bvh.read_bvh(write(tmp_path, TINY, "tiny.bvh"))
    assert m.joint_names == ("Hips", "Chest") and m.num_frames == 4 and m.frame_time == 0.5
    assert m.joints[0].rotation_order == "ZXY" and m.joints[0].position_axes == "XYZ"
    pos, _, ends = bvh.forward_kinematics(m)
    # Frame 0: the rest pose, offsets stacked along +y.
    # Frame 1: the root at (1, 2, 3) turned Rz(90) (x -> y, y -> -x): the chest offset (0, 10, 0) becomes
    #   (-10, 0, 0), so the chest sits at (-9, 2, 3); the chest's Rx(90) turns its end site (0, 5, 0) to
    #   (0, 0, 5), which Rz(90) keeps: (-9, 2, 8).
    # Frame 2: the root's ZXY channels (90, 90, 0) compose as Rz(90) Rx(90): (0, 10, 0) -> Rx -> (0, 0, 10)
    #   -> Rz -> (0, 0, 10); the end site (0, 15, 0) likewise goes to (0, 0, 15). (The other order,
    #   Rx(90) Rz(90), would give (-10, 0, 0).)
    # Frame 3: the root is Rz(0) Rx(90) Ry(90): Ry keeps (0, 10, 0), Rx sends it to (0, 0, 10). The chest adds
    #   Rz(90): its end site (0, 5, 0) -> Rz -> (-5, 0, 0) -> Ry(90) (x -> -z) -> (0, 0, 5) -> Rx(90) (z -> -y)
    #   -> (0, -5, 0), so the end site is at (0, 0, 10) + (0, -5, 0).
    want_chest = [(0, 10, 0), (-9, 2, 3), (0, 0, 10), (0, 0, 10)]
    want_end = [(0, 15, 0), (-9, 2, 8), (0, 0, 15), (0, -5, 10)]
    np.testing.assert_allclose(pos[:, 0], [(0, 0, 0), (1, 2, 3), (0, 0, 0), (0, 0, 0)], atol=1e-9)
    np.testing.assert_allclose(pos[:, 1], want_chest, atol=1e-9)
    np.testing.assert_allclose(ends[:, 0], want_end, atol=1e-9)
    np.testing.assert_allclose(bvh.rest_positions(m), [(0, 0, 0), (0, 10, 0), (0, 15, 0)], atol=0)


@pytest.mark.parametrize("order", ORDERS)
def test_every_rotation_order_against_scipy(tmp_path, order):
    angles = RNG.uniform(-180, 180, size=(20, 3))
    angles[:, 1] = RNG.uniform(-89, 89, size=20)
    channels = " ".join(f"{a}rotation" for a in order)
    rows = "\n".join(f"0 0 0 {a[0]} {a[1]} {a[2]}" for a in angles)
    text = (
        f"HIERARCHY\nROOT Hips\n{{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition {channels}\n"
        f"  End Site\n  {{\n    OFFSET 0 0 0\n  }}\n}}\nMOTION\nFrames: 20\nFrame Time: 0.1\n{rows}\n"
    )
    m = bvh.read_bvh(write(tmp_path, text, "order.bvh"))
    ref = Rotation.from_euler(order, angles, degrees=True)  # upper case: intrinsic, R = R_a R_b R_c
    assert same_rotation(bvh.local_rotations(m)[:, 0], wxyz(ref))
    # The writer's decomposition is scipy's (middle angle in [-90, 90]) and inverts the reader's.
    q = wxyz(ref)
    np.testing.assert_allclose(quat_to_euler(q, order), ref.as_euler(order), atol=1e-9)
    assert same_rotation(euler_to_quat(quat_to_euler(q, order), order), q)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_round_trip_at_gimbal_lock(order):
    angles = np.array([[30.0, 90.0, 0.0], [-120.0, -90.0, 45.0], [10.0, 89.9999, 20.0], [0, 0, 0], [180, 0, 180]])
    q = euler_to_quat(np.deg2rad(angles), order)
    assert same_rotation(q, wxyz(Rotation.from_euler(order, angles, degrees=True)))
    back = quat_to_euler(q, order)
    assert np.abs(back[:, 1]).max() <= np.pi / 2 + 1e-12
    assert same_rotation(euler_to_quat(back, order), q, tol=1e-9)


def test_chain_positions_against_scipy_for_mixed_orders(tmp_path):
    """A 3-joint chain whose joints use different orders; positions composed with scipy independently."""
    orders = ("YXZ", "XZY", "ZYX")
    offsets = np.array([[0.0, 0, 0], [3.0, -4.0, 12.0], [0.0, 7.5, -2.5]])
    tip = np.array([1.0, 2.0, 3.0])
    frames = RNG.uniform(-170, 170, size=(10, 12))
    frames[:, :3] = RNG.normal(size=(10, 3)) * 50
    text = (
        "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition "
        + " ".join(f"{a}rotation" for a in orders[0])
        + "\nJOINT B\n{\nOFFSET 3 -4 12\nCHANNELS 3 "
        + " ".join(f"{a}rotation" for a in orders[1])
        + "\nJOINT C\n{\nOFFSET 0 7.5 -2.5\nCHANNELS 3 "
        + " ".join(f"{a}rotation" for a in orders[2])
        + "\nEnd Site\n{\nOFFSET 1 2 3\n}\n}\n}\n}\nMOTION\nFrames: 10\nFrame Time: 0.01\n"
        + "\n".join(" ".join(repr(float(v)) for v in row) for row in frames)
        + "\n"
    )
    m = bvh.read_bvh(write(tmp_path, text, "chain.bvh"))
    pos, rot, ends = bvh.forward_kinematics(m)
    ra = Rotation.from_euler(orders[0], frames[:, 3:6], degrees=True)
    rb = ra * Rotation.from_euler(orders[1], frames[:, 6:9], degrees=True)
    rc = rb * Rotation.from_euler(orders[2], frames[:, 9:12], degrees=True)
    pa = frames[:, :3]
    pb = pa + ra.apply(offsets[1])
    pc = pb + rb.apply(offsets[2])
    np.testing.assert_allclose(pos, np.stack((pa, pb, pc), axis=1), atol=1e-9)
    np.testing.assert_allclose(ends[:, 0], pc + rc.apply(tip), atol=1e-9)
    assert same_rotation(rot[:, 2], wxyz(rc))


def test_root_channel_layouts(tmp_path):
    """Rotations before positions, interleaved, a rotation-only root (it stays at its OFFSET), lower case."""
    text = (
        "HIERARCHY\nROOT R\n{\nOFFSET 5 6 7\nCHANNELS 6 Zrotation Xposition yrotation Yposition XROTATION Zposition\n"
        "JOINT J\n{\nOFFSET 0 1 0\nCHANNELS 2 Yrotation Xrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n}\n"
        "MOTION\nFrames: 1\nFrame Time: 0.0333333\n10 1 20 2 30 3 40 50\n"
    )
    m = bvh.parse_bvh(text)
    assert m.joints[0].channels == ("Zrotation", "Xposition", "Yrotation", "Yposition", "Xrotation", "Zposition")
    np.testing.assert_allclose(bvh.local_translations(m)[0, 0], [1, 2, 3])  # channels replace the OFFSET
    ref = Rotation.from_euler("ZYX", [10, 20, 30], degrees=True)
    assert same_rotation(bvh.local_rotations(m)[0, 0], wxyz(ref))
    assert same_rotation(bvh.local_rotations(m)[0, 1], wxyz(Rotation.from_euler("YX", [40, 50], degrees=True)))
    assert m.frame_time == 1 / 30  # a truncated 1/30 snaps to it
    rot_only = text.replace(
        "CHANNELS 6 Zrotation Xposition yrotation Yposition XROTATION Zposition", "CHANNELS 1 Zrotation"
    )
    m2 = bvh.parse_bvh(rot_only.replace("10 1 20 2 30 3 40 50", "90 40 50"))
    np.testing.assert_allclose(bvh.local_translations(m2)[0, 0], [5, 6, 7])
    np.testing.assert_allclose(bvh.forward_kinematics(m2)[0][0, 1], [4, 6, 7], atol=1e-12)  # Rz(90) (0,1,0)


@pytest.mark.parametrize(
    ("literal", "want"),
    [
        ("0.008333", 1 / 120),
        ("0.0083333", 1 / 120),
        ("0.00833299986", 0.00833299986),
        ("0.041708", 0.041708),
        ("0.5", 0.5),
        ("0.016667", 1 / 60),  # rounded, not cut
        ("0.016666", 1 / 60),
        ("0.4", 0.4),  # not 1/2: 0.5 cut to one decimal is 0.5
        ("0.6", 0.6),
        ("0.035", 0.035),  # 1/29 = 0.0345 shows as 0.034
        ("0.03", 0.03),  # one significant digit: kept
        ("0.033", 1 / 30),
        ("0.12", 0.12),  # two digits snap only to a capture rate: not 1/8 (round(12.5) is 12)
        ("0.015", 0.015),  # not 1/67
        ("0.045", 0.045),  # not 1/22
        ("0.042", 1 / 24),  # film, cut
        ("0.0083", 1 / 120),
    ],
)
def test_frame_time_snaps_only_when_cut_to_the_digits_shown(literal, want):
    assert bvh.parse_bvh(TINY.replace("Frame Time: 0.5", f"Frame Time: {literal}")).frame_time == want


def test_write_read_round_trip(tmp_path):
    m = bvh.read_bvh(write(tmp_path, TINY, "tiny.bvh"))
    frames = m.frames + RNG.normal(size=m.frames.shape) * 10
    m = bvh.BVHMotion(m.joints, m.end_sites, 1 / 120, frames, "x")
    back = bvh.read_bvh(bvh.write_bvh(tmp_path / "out.bvh", m))
    assert back.joint_names == m.joint_names and back.frame_time == 1 / 120
    assert [j.channels for j in back.joints] == [j.channels for j in m.joints]
    np.testing.assert_allclose(back.frames, frames, atol=5e-7)  # 6 decimals
    np.testing.assert_allclose(back.end_sites[0].offset, [0, 5, 0])
    # A frame time that happens to be short (walk's 0.033332 s / 4) is written to 17 digits and never snapped.
    odd = bvh.BVHMotion(m.joints, m.end_sites, 0.033332 / 4, frames, "x")
    assert bvh.read_bvh(bvh.write_bvh(tmp_path / "odd.bvh", odd)).frame_time == 0.033332 / 4


def _linear_motion(n: int, rate: float) -> bvh.BVHMotion:
    """Root x = 100 t, root Zrotation = 90 t degrees, chest Xrotation = -45 t: linear in time t."""
    t = np.arange(n) / rate
    frames = np.zeros((n, 9))
    frames[:, 0] = 100 * t
    frames[:, 3] = 90 * t
    frames[:, 7] = -45 * t
    tiny = bvh.parse_bvh(TINY)
    return bvh.BVHMotion(tiny.joints, tiny.end_sites, 1 / rate, frames)


def test_resample_120_to_30_hz_keeps_every_fourth_frame():
    m = _linear_motion(121, 120.0)
    trans, rot = resample(m.frame_time, 30.0, bvh.local_translations(m), bvh.local_rotations(m))
    assert trans.shape == (31, 2, 3) and rot.shape == (31, 2, 4)
    np.testing.assert_allclose(trans, bvh.local_translations(m)[::4], atol=1e-12)
    assert same_rotation(rot, bvh.local_rotations(m)[::4])


def test_resample_120_to_50_hz_interpolates_between_frames():
    m = _linear_motion(121, 120.0)  # 1 s: 51 frames at 50 Hz, most between two input frames
    trans, rot = resample(m.frame_time, 50.0, bvh.local_translations(m), bvh.local_rotations(m))
    t = np.arange(51) / 50
    assert trans.shape[0] == 51
    np.testing.assert_allclose(trans[:, 0, 0], 100 * t, atol=1e-9)
    want = np.stack(
        [
            wxyz(Rotation.from_euler("Z", 90 * t[:, None], degrees=True)),
            wxyz(Rotation.from_euler("X", -45 * t[:, None], degrees=True)),
        ],
        axis=1,
    )
    assert same_rotation(rot, want)  # slerp of a rotation about one axis at a constant rate is exact


def test_resample_never_extrapolates_past_the_last_frame():
    m = _linear_motion(10, 120.0)  # 0.075 s: frames at 0, 1/30, 2/30 only
    trans, rot = resample(m.frame_time, 30.0, bvh.local_translations(m), bvh.local_rotations(m))
    assert len(trans) == 3 and trans[-1, 0, 0] <= 100 * 9 / 120 + 1e-12
    assert R.quat_to_axis_angle(rot[-1, 0])[1] <= np.deg2rad(90 * 9 / 120) + 1e-12


# ---------------------------------------------------------------- bad files: file, line (frame), field


def test_truncated_motion_block(tmp_path):
    p = write(tmp_path, TINY.rsplit("\n", 2)[0] + "\n")  # the last frame line is gone
    with pytest.raises(
        MotionDataError,
        match=r"bad\.bvh: line 21: the MOTION block ends after 3 frames, but field 'Frames' \(line 17\) declares 4",
    ):
        bvh.read_bvh(p)


def test_frame_with_the_wrong_number_of_values(tmp_path):
    p = write(tmp_path, TINY.replace("1 2 3  90 0 0  0 90 0", "1 2 3  90 0 0  0 90"))
    with pytest.raises(
        MotionDataError, match=r"bad\.bvh: line 20, frame 1: 8 values, but the HIERARCHY declares 9 channels"
    ):
        bvh.read_bvh(p)


def test_channels_line_that_lists_fewer_than_it_declares(tmp_path):
    p = write(tmp_path, TINY.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Xrotation"))
    with pytest.raises(
        MotionDataError, match=r"bad\.bvh: line 9: CHANNELS of joint 'Chest' declares 3 channels but lists 2"
    ):
        bvh.read_bvh(p)


def test_nan_names_line_frame_and_channel(tmp_path):
    p = write(tmp_path, TINY.replace("0 0 0  90 90 0  0 0 0", "0 0 0  90 90 0  0 nan 0"))
    with pytest.raises(
        MotionDataError, match=r"bad\.bvh: line 21, frame 2: joint 'Chest' channel Xrotation is not finite \(nan\)"
    ):
        bvh.read_bvh(p)


def test_value_that_is_not_a_number(tmp_path):
    p = write(tmp_path, TINY.replace("1 2 3  90 0 0", "1 2 abc  90 0 0"))
    with pytest.raises(
        MotionDataError, match=r"bad\.bvh: line 20, frame 1: joint 'Hips' channel Zposition is not a number \('abc'\)"
    ):
        bvh.read_bvh(p)


def test_unknown_channel_name(tmp_path):
    p = write(tmp_path, TINY.replace("Zposition Zrotation", "Zposition Zrot"))
    with pytest.raises(
        MotionDataError,
        match=r"bad\.bvh: line 5: CHANNELS of joint 'Hips': unknown channel 'Zrot'; expected one of Xposition",
    ):
        bvh.read_bvh(p)


def test_missing_frame_time(tmp_path):
    p = write(tmp_path, TINY.replace("Frame Time: 0.5\n", ""))
    with pytest.raises(
        MotionDataError,
        match=r"bad\.bvh: line 18: missing field 'Frame Time' \(expected 'Frame Time: <seconds>'\), got '0 0 0 0",
    ):
        bvh.read_bvh(p)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("Frame Time: 0.5", "Frame Time: 0"), r"line 18: field 'Frame Time' is '0'; it must be > 0"),
        (("Frames: 4", "Frames: 3"), r"line 22: frame 3 is more than field 'Frames' \(line 17\) declares \(3\)"),
        (("Frames: 4", "Frames four"), r"line 17: expected 'Frames: <count>' after MOTION, got 'Frames four'"),
        (("MOTION", "MOTON"), r"bad\.bvh: no MOTION section"),
        (("OFFSET 0 10 0", "OFFSET 0 ten 0"), r"line 8: OFFSET of joint 'Chest' needs 3 numbers, got '0 ten 0'"),
        (("JOINT Chest", "JOINT Hips"), r"line 6: joint name 'Hips' is declared twice \(first on line 2\)"),
        (
            ("    }\n  }\n}\n", "    }\n  }\n"),
            r"line 15: the HIERARCHY ends where a JOINT, End Site or '\}' closing joint 'Hips'",
        ),
        (("Xposition Yposition", "Xposition Xposition"), r"line 5: CHANNELS of joint 'Hips' lists 'Xposition' twice"),
    ],
)
def test_other_malformed_files(tmp_path, edit, message):
    assert edit[0] in TINY
    with pytest.raises(MotionDataError, match=message):
        bvh.read_bvh(write(tmp_path, TINY.replace(*edit)))


def test_missing_file(tmp_path):
    with pytest.raises(MotionDataError, match=r"nope\.bvh: BVH file not found"):
        bvh.read_bvh(tmp_path / "nope.bvh")
