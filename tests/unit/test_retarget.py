"""Retargeting: IK in MuJoCo, source scaling, clean-up, bone maps; numbers by hand or from independent parsers."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from ampkit import rotations as R
from ampkit.characters import get_character
from ampkit.errors import ConfigError
from ampkit.motion.clip import load_clip
from ampkit.motion.formats import dog_json
from ampkit.retarget.cleanup import (
    CleanupConfig,
    contacts,
    foot_geometry,
    horizontal_speed,
    phases,
    pinned_targets,
    runs,
)
from ampkit.retarget.ik import IKTargets, body_ids
from ampkit.retarget.names import body_map, read_map_file
from ampkit.retarget.pipeline import LAIKAGO_TO_A1, feet_of, retarget_clip
from ampkit.retarget.report import retarget_report
from ampkit.retarget.source import (
    BodyMap,
    SourceMotion,
    calibrate_scale,
    clip_poses,
    identity_map,
    mapped_length,
    resample_source,
    rest_facing,
    rest_positions,
    source_from_clip,
)

needs_dogs = pytest.mark.skipif(not dog_json.available_clips()[0], reason=dog_json.available_clips()[1] or "no clips")
HUMANOID = get_character("humanoid")


def test_the_humanoid_walk_retargeted_onto_itself_is_unchanged():
    clip = load_clip("humanoid3d_walk")
    r = retarget_clip(clip, HUMANOID, identity_map(HUMANOID), cleanup=None)
    p0, _ = clip_poses(clip)
    p1, _ = clip_poses(r.clip)
    assert r.scale == pytest.approx(1.0, abs=1e-12)
    assert np.abs(p1 - p0).max() < 1e-3  # every body of every frame within 1 mm (0.69 mm measured)
    assert np.median(np.linalg.norm(p1 - p0, axis=-1)) < 1e-4


def test_mapped_length_and_scale_by_hand():
    # a chain 0 -> 1 -> 2 -> 3 with 2 unmapped: lengths |p1 - p0| + |p3 - p1| = 1 + 5
    rest = np.array([[0, 0, 0], [1, 0, 0], [1, 2, 0], [4, 4, 0]], dtype=float)
    assert mapped_length([-1, 0, 1, 2], rest, [0, 1, 3]) == pytest.approx(1.0 + 5.0)
    # the humanoid onto itself: scale 1; a source twice as large: scale 1/2
    src = source_from_clip(load_clip("humanoid3d_walk"))
    big = SourceMotion("big", "test", src.names, src.parents, 2 * src.rest, 2 * src.positions, src.rotations,
                       src.frame_dt, src.loop)  # fmt: skip
    m = identity_map(HUMANOID)
    assert calibrate_scale(src, HUMANOID, m) == pytest.approx(1.0, abs=1e-12)
    assert calibrate_scale(big, HUMANOID, m) == pytest.approx(0.5, abs=1e-12)


def test_a_source_twice_as_large_lands_on_the_humanoid_at_its_own_size():
    src = source_from_clip(load_clip("humanoid3d_walk"))
    big = SourceMotion("big", "test", src.names, src.parents, 2 * src.rest, 2 * src.positions, src.rotations,
                       src.frame_dt, src.loop)  # fmt: skip
    a = retarget_clip(src, HUMANOID, identity_map(HUMANOID), cleanup=None)
    b = retarget_clip(big, HUMANOID, identity_map(HUMANOID), cleanup=None)
    assert b.scale == pytest.approx(0.5)
    assert np.abs(b.targets.positions - a.targets.positions).max() < 1e-9  # segments take the target's lengths


def test_rest_facing_finds_a_quarter_turn():
    rest = rest_positions(HUMANOID)
    q = R.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.array(np.pi / 2))
    turned = R.quat_rotate(np.broadcast_to(q, (len(rest), 4)), rest)  # the same pose facing +y
    names = HUMANOID.skeleton().body_names
    ident = np.tile([1.0, 0, 0, 0], (1, len(names), 1))
    src = SourceMotion("t", "test", names, (-1,) * len(names), turned, turned[None], ident, np.zeros(0), False, None)
    assert rest_facing(src, HUMANOID, identity_map(HUMANOID)) == pytest.approx(np.pi / 2, abs=1e-9)


def test_resample_source_interpolates_positions_and_slerps_rotations():
    q1 = R.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.array(1.0))
    pos = np.array([[[0.0, 0, 0]], [[1.0, 2, 0]]])
    rot = np.stack([np.array([[1.0, 0, 0, 0]]), q1[None]])
    src = SourceMotion("t", "test", ("a",), (-1,), np.zeros((1, 3)), pos, rot, np.array([0.1]), False)
    out = resample_source(src, 20.0)
    assert out.positions.shape == (3, 1, 3)
    np.testing.assert_allclose(out.positions[1, 0], [0.5, 1.0, 0.0], atol=1e-12)
    half = R.quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.array(0.5))
    np.testing.assert_allclose(out.rotations[1, 0], half, atol=1e-12)
    np.testing.assert_allclose(out.frame_dt, [0.05, 0.05])
    # 0.0332 s is 0.996 of a frame at 30 fps: 2 frames (as frame_count counts), the second at the end
    short = SourceMotion("t", "test", ("a",), (-1,), np.zeros((1, 3)), pos, rot, np.array([0.0332]), False)
    two = resample_source(short, 30.0)
    assert two.positions.shape == (2, 1, 3)
    np.testing.assert_allclose(two.positions[1, 0], [1.0, 2.0, 0.0], atol=1e-12)


def test_clean_up_pieces_by_hand():
    assert runs(np.array([0, 1, 1, 0, 1, 0, 0, 1], dtype=bool)) == [(1, 3), (4, 5), (7, 8)]
    h = np.array([[0.00], [0.01], [0.05], [0.00]])
    sp = np.array([[0.1], [0.1], [0.1], [0.5]])
    assert contacts(h, sp, CleanupConfig(contact_height=0.02, contact_speed=0.3)).ravel().tolist() == [
        True, True, False, False]  # fmt: skip
    pos = np.array([[[0.0, 0, 0]], [[0.3, 0.4, 0]], [[0.6, 0.8, 0]]])
    np.testing.assert_allclose(horizontal_speed(pos, 0.1).ravel(), [5.0, 5.0, 5.0])
    tg = IKTargets(("foot",), np.array([[[0.0, 0, 0.1]], [[0.2, 0, 0.12]], [[0.4, 0, 0.3]]]))
    foot = tg.positions.copy()
    height = np.array([[0.02], [0.04], [0.2]])
    out = pinned_targets(tg, [0], foot, height, np.array([[True], [True], [False]]), 7.0)
    # the first two frames pinned at their mean x = 0.1, origin height mean(0.1 - 0.02, 0.12 - 0.04) = 0.08
    np.testing.assert_allclose(out.positions[:2, 0], [[0.1, 0, 0.08]] * 2, atol=1e-12)
    np.testing.assert_allclose(out.positions[2, 0], [0.4, 0, 0.3])
    np.testing.assert_allclose(out.weights, [[7.0], [7.0], [1.0]])


def test_a_contact_phase_over_a_loops_wrap_is_one_phase_pinned_one_loop_apart():
    flags = np.array([1, 1, 0, 0, 1, 0, 1, 1, 1], dtype=bool)
    got = [(f.tolist(), w.tolist()) for f, w in phases(flags, loop=True)]
    assert got == [([6, 7, 8, 0, 1], [False, False, False, True, True]), ([4], [False])]
    assert [f.tolist() for f, _ in phases(flags)] == [[0, 1], [4], [6, 7, 8]]  # not a loop: three runs
    assert [f.tolist() for f, _ in phases(np.ones(3, dtype=bool), loop=True)] == [[0, 1, 2]]
    # a foot sliding +0.1 m a frame through frames 3, 4 | 0, 1 of a loop that travels 1 m from frame 0 to 4
    x = np.array([0.1, 0.2, 0.5, 1.0, 1.1])
    foot = np.stack([x, np.zeros(5), np.full(5, 0.05)], axis=-1)[:, None, :]
    tg = IKTargets(("foot",), foot.copy())
    contact = np.array([[True], [True], [False], [True], [True]])
    h = np.full((5, 1), 0.05)
    out = pinned_targets(tg, [0], foot, h, contact, 9.0, np.array([1.0, 0.0]), seam=0.05)
    # one phase: x 1.0, 1.1, then 0.1 + 1 and 0.2 + 1 a loop on; mean 1.1, so 1.1 at its end and 0.1 at the start
    np.testing.assert_allclose(out.positions[:, 0, 0], [0.1, 0.1, 0.5, 1.1, 1.1], atol=1e-12)
    np.testing.assert_allclose(out.positions[[0, 1, 3, 4], 0, 2], 0.0, atol=1e-12)  # the sole on the floor
    np.testing.assert_allclose(out.weights[:, 0], [9.0, 9.0, 1.0, 9.0, 9.0])
    split = [0.15, 0.15, 0.5, 1.05, 1.05]  # two phases, each pinned at its own mean
    np.testing.assert_allclose(pinned_targets(tg, [0], foot, h, contact, 9.0).positions[:, 0, 0], split, atol=1e-12)
    # travel 0.8 m: the foot's last position lies 0.2 m from its first one loop on, past the 0.05 m seam
    turned = pinned_targets(tg, [0], foot, h, contact, 9.0, np.array([0.8, 0.0]), seam=0.05)
    np.testing.assert_allclose(turned.positions[:, 0, 0], split, atol=1e-12)


def _urdf_limits(path) -> dict[str, tuple[float, float]]:
    root = ET.parse(path).getroot()
    out = {}
    for j in root.iter("joint"):
        lim = j.find("limit")
        if j.get("type") == "revolute" and lim is not None:
            out[j.get("name")] = (float(lim.get("lower")), float(lim.get("upper")))
    return out


@needs_dogs
def test_dog_trot_onto_the_a1_stays_in_the_urdf_limits_and_cleans_up():
    a1 = get_character("a1")
    r = retarget_clip(load_clip("dog_trot"), a1, LAIKAGO_TO_A1)
    limits = _urdf_limits(a1.urdf_path)  # read here with ElementTree, not through ampkit's URDF reader
    assert len(limits) == 12
    names = a1.skeleton().dof_joint_names
    for k, n in enumerate(names):
        lo, hi = limits[n]
        assert (r.clip.dof_pos[:, k] >= lo - 1e-9).all() and (r.clip.dof_pos[:, k] <= hi + 1e-9).all(), n
    rep = retarget_report(r)
    toes = [i for i, b in enumerate(r.targets.bodies) if b.endswith("_toe")]
    assert r.ik.position_error[:, toes].mean() < 3e-3  # toes within 3 mm of their targets after IK (1 mm measured)
    assert rep["scale"] == pytest.approx(0.821, abs=1e-3)
    assert rep["limit_violations"] == 0
    assert rep["foot_skate_after"] < 0.1 * rep["foot_skate_before"]  # 194 -> 3 mm/s measured
    assert rep["penetration_max_after"] < 1e-9


def test_the_key_body_error_after_clean_up_leaves_out_its_ground_shift():
    from dataclasses import replace

    from ampkit.retarget.cleanup import CleanupResult
    from ampkit.retarget.ik import IKTargets
    from ampkit.retarget.report import key_body_error

    a1 = get_character("a1")
    r = retarget_clip(load_clip("laikago_walk"), a1, LAIKAGO_TO_A1)
    import mujoco

    q = r.ik.qpos
    d, ids = mujoco.MjData(r.model), body_ids(r.model, r.targets.bodies)
    at = np.zeros((len(q), len(ids), 3))
    for t in range(len(q)):
        d.qpos[:] = q[t]
        mujoco.mj_kinematics(r.model, d)
        at[t] = d.xpos[ids]
    exact = IKTargets(r.targets.bodies, at)  # targets where the IK's bodies are
    assert key_body_error(r.model, q, exact.bodies, exact.positions).max() < 1e-12
    lifted = q.copy()
    lifted[:, 2] += 0.025  # a clean-up that only moved the motion 25 mm up, onto the floor
    r2 = replace(r, targets=exact, cleanup=CleanupResult(lifted, r.cleanup.contact, 0.025, 0))
    rep = retarget_report(r2)
    assert rep["ground_shift"] == 0.025 and rep["key_error_max"] < 1e-9  # 25 mm when the shift counted as error


@needs_dogs
def test_a_toe_planted_over_the_loops_wrap_stays_put_into_the_next_loop():
    a1 = get_character("a1")
    r = retarget_clip(load_clip("dog_pace"), a1, LAIKAGO_TO_A1)  # 39 frames at 60 Hz
    q, c = r.cleanup.qpos, r.cleanup.contact
    pos, _ = foot_geometry(r.model, q, body_ids(r.model, feet_of(a1)))
    over = [f for f in range(c.shape[1]) if c[0, f] and c[1, f] and c[-1, f]]
    assert len(over) == 2  # two toes land before the clip ends and lift after it starts again
    step = np.linalg.norm(pos[1, over, :2] + (q[-1, :2] - q[0, :2]) - pos[-1, over, :2], axis=-1)
    assert step.max() < 1e-3  # measured 0.1-0.2 mm; 29-43 mm when each end of the phase had its own pin


@needs_dogs
def test_a_spin_that_turns_as_it_loops_keeps_its_phases_apart_at_the_wrap():
    src = resample_source(source_from_clip(load_clip("dog_spin")), 30.0)  # its toes' ends lie 0.27-0.38 m apart
    rep = retarget_report(retarget_clip(src, get_character("a1"), LAIKAGO_TO_A1))
    assert rep["key_error_max"] < 0.05  # measured 29.6 mm; 202 mm with the wrap's phases joined
    assert rep["foot_skate_after"] < 0.005  # 0.2 mm/s; 18.7 joined


@needs_dogs
def test_a1_clips_load_by_name():
    c = load_clip("a1_dog_pace")
    assert c.character.name == "a1" and c.num_frames == load_clip("dog_pace").num_frames
    with pytest.raises(ConfigError, match="animates 'a1'"):
        load_clip("a1_dog_pace", "laikago")


def _mixamo_bones() -> tuple[str, ...]:
    sides = [f"mixamorig:{s}{b}" for s in ("Right", "Left") for b in ("UpLeg", "Leg", "Foot", "Arm", "ForeArm", "Hand")]
    return ("mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Neck", *sides)


def test_a_mixamo_skeleton_maps_by_its_names():
    bm, label = body_map(_mixamo_bones(), HUMANOID)
    assert label == "CMU/Mixamo/LAFAN1"
    d = dict((t, s) for s, t in bm.pairs)
    assert d["root"] == "mixamorig:Hips" and d["left_wrist"] == "mixamorig:LeftHand"
    assert d["right_knee"] == "mixamorig:RightLeg"
    assert len(bm.pairs) == 15 and bm.weight_array()[0] == 10.0


def test_a_map_file_names_bones_with_or_without_their_prefix(tmp_path):
    f = tmp_path / "map.toml"
    body = {"root": "Hips", "neck": "Neck", "right_wrist": "RightHand", "left_wrist": "LeftHand",
            "right_ankle": "RightFoot", "left_ankle": "LeftFoot"}  # fmt: skip
    for prefix in ("", "mixamorig:"):
        f.write_text("[bodies]\n" + "".join(f'{k} = "{prefix}{v}"\n' for k, v in body.items()))
        bm, _ = body_map(_mixamo_bones(), HUMANOID, f)
        d = dict((t, s) for s, t in bm.pairs)
        assert d["root"] == "mixamorig:Hips" and d["left_ankle"] == "mixamorig:LeftFoot" and len(d) == 6


def test_bone_map_errors_name_the_bone_and_the_fix(tmp_path):
    bones = tuple(b for b in _mixamo_bones() if "LeftHand" not in b)
    with pytest.raises(ConfigError, match=r"bones \['LeftHand'\] that the file lacks.*--map"):
        body_map(bones, HUMANOID, source="walk.bvh")
    f = tmp_path / "map.toml"
    f.write_text('[bodies]\nroot = "Hips"\n')
    need = r"bodies \['right_wrist', 'left_wrist', 'right_ankle', 'left_ankle', 'neck'\]"
    with pytest.raises(ConfigError, match=need):
        body_map(("Hips",), HUMANOID, f)
    f.write_text('[bodies]\nroot = "Hips"\nelbow = "X"\n')
    with pytest.raises(ConfigError, match=r"has no bodies \['elbow'\]"):
        body_map(("Hips", "X"), HUMANOID, f)
    f.write_text("[bodies]\nroot = 3\n")
    with pytest.raises(ConfigError, match="root must be a bone name in quotes"):
        read_map_file(f)
    f.write_text("bodies = [")
    with pytest.raises(ConfigError, match="not a readable TOML"):
        read_map_file(f)
    with pytest.raises(ConfigError, match="no such file"):
        read_map_file(tmp_path / "none.toml")
    for value, what in (("true", "True"), ("nan", "nan"), ("inf", "inf"), ("-1", "-1")):
        f.write_text(f'[bodies]\nroot = "Hips"\n[weights]\nroot = {value}\n')
        with pytest.raises(ConfigError, match=rf"map.toml: \[weights\] root = {what}: a weight is a finite number"):
            read_map_file(f)
    f.write_text('[bodies]\nroot = "Hips"\n[weight]\nroot = 50\n')  # a misspelt table is not silently ignored
    with pytest.raises(ConfigError, match=r"unknown table\(s\) \['weight'\]; a map has \[bodies\]"):
        read_map_file(f)
    f.write_text('[bodies]\nroot = "Hips"\n[weights]\nrigth_ankle = 50\n')  # a typo is not silently ignored
    with pytest.raises(ConfigError, match=r"\[weights\] rigth_ankle: not a body under \[bodies\]"):
        read_map_file(f)


def test_ik_targets_check_their_shapes():
    with pytest.raises(ConfigError, match="positions"):
        IKTargets(("a", "b"), np.zeros((3, 1, 3)))
    with pytest.raises(ConfigError, match="weights"):
        IKTargets(("a",), np.zeros((3, 1, 3)), weights=np.ones(2))
    with pytest.raises(ConfigError, match="root pair"):
        BodyMap(())


def test_rest_offset_axes_scale_by_their_own_ratio_only_where_both_offsets_have_them():
    from ampkit.retarget.source import _ratio

    # a chest 1e-5 m ahead of the source's root, exactly above the target's: the forward axis takes the
    # lengths' ratio (1), not 0 / 1e-5 = 0, which would erase the chest's lean
    np.testing.assert_allclose(_ratio(np.array([0.0, 0.0, 0.2362]), np.array([1e-5, 0.0, 0.2362]), 7.0), [1, 1, 1])
    # hips 0.1 m apart in the source, 0.08 in the target: every axis 0.8 (the others by length)
    np.testing.assert_allclose(_ratio(np.array([0.0, 0.08, 0.0]), np.array([0.0, 0.1, 0.0]), 7.0), [0.8] * 3)
    # both axes substantial: their own ratios, 0.05 / 0.1 and 1; z by length, sqrt(0.0125) / sqrt(0.02)
    got = _ratio(np.array([0.05, 0.1, 0.0]), np.array([0.1, 0.1, 0.0]), 7.0)
    np.testing.assert_allclose(got, [0.5, 1.0, np.sqrt(0.0125 / 0.02)])
    # opposite signs on x: by length (equal lengths: 1); a source offset of ~0: the fallback
    np.testing.assert_allclose(_ratio(np.array([-0.05, 0.1, 0.0]), np.array([0.05, 0.1, 0.0]), 7.0), [1, 1, 1])
    np.testing.assert_allclose(_ratio(np.array([0.0, 0.1, 0.0]), np.zeros(3), 7.0), [7.0] * 3)


def test_frames_at_limit_counts_either_end_of_each_range():
    from ampkit.characters.mjcf import load_model
    from ampkit.characters.quadruped import A1
    from ampkit.retarget.ik import limited_hinges
    from ampkit.retarget.report import frames_at_limit

    model = load_model(A1)  # the Laikago's URDF gives its hinges no limits
    (name, adr, lo, hi), (other, adr2, lo2, hi2) = limited_hinges(model)[:2]
    q = np.tile(np.asarray(model.qpos0, dtype=np.float64), (4, 1))
    q[:, adr2] = 0.5 * (lo2 + hi2)
    q[:, adr] = [lo, 0.5 * (lo + hi), hi, hi - 1e-6]  # at the lower end, inside, at the upper end, 1e-6 rad in
    counts = frames_at_limit(model, q)
    assert counts[name] == 2 and counts[other] == 0
