"""``ampkit motion export --format bvh`` and ``ampkit motion import``: round trips, what a viewer sees, clean errors.

Tolerances of the round trip (export -> import, both at 30 fps): joint and root rotations within
1e-5 rad (the angle of q_ref^-1 q), hinge angles within 1e-5 rad, root positions within 1e-6 m, and
forward-kinematics body positions within 1e-5 m. The file stores 6 decimals of degrees and
centimetres, so the measured errors are about 1e-8.
"""

import json

import numpy as np
import pytest
import torch

from ampkit import rotations as R
from ampkit.cli import main
from ampkit.errors import MotionDataError
from ampkit.motion.clip import load_clip
from ampkit.motion.commands import export_arrays
from ampkit.motion.formats import bvh
from ampkit.motion.skeleton_map import bvh_to_clip, file_axes

ROT_TOL, POS_TOL, BODY_TOL = 1e-5, 1e-6, 1e-5


def rotation_error(skel, dof_a, dof_b):
    """Largest angle between the joint rotations of two DoF arrays ``[T, ndof]``, radians."""
    qa = skel.joint_quats(torch.as_tensor(dof_a)).numpy()
    qb = skel.joint_quats(torch.as_tensor(dof_b)).numpy()
    return float(R.quat_to_axis_angle(R.quat_mul(R.quat_conj(qa), qb))[1].max())


def export_import(tmp_path, clip_name, export_args=(), import_args=()):
    out_bvh, out_npz = tmp_path / "clip.bvh", tmp_path / "clip.npz"
    assert main(["motion", "export", clip_name, "--format", "bvh", "-o", str(out_bvh), *export_args]) == 0
    assert main(["motion", "import", str(out_bvh), "-o", str(out_npz), *import_args]) == 0
    return out_bvh, np.load(out_npz)


@pytest.mark.parametrize("clip_name", ["humanoid3d_walk", "humanoid3d_backflip", "laikago_walk"])
def test_round_trip_reproduces_the_clip(tmp_path, clip_name, capsys):
    src = load_clip(clip_name)
    skel = src.character.skeleton()
    ref = export_arrays(src, 30.0)  # the clip sampled at the export's times
    _, z = export_import(tmp_path, clip_name)
    assert str(z["character"]) == src.character.name and float(z["fps"]) == 30.0
    assert z["root_pos"].shape == ref["root_pos"].shape
    assert rotation_error(skel, ref["dof_pos"], z["dof_pos"]) < ROT_TOL
    hinges = [o for k, o in zip(skel.joint_kinds, skel.dof_offsets, strict=True) if k == "hinge"]
    assert np.abs(ref["dof_pos"][:, hinges] - z["dof_pos"][:, hinges]).max() < ROT_TOL
    root_err = R.quat_to_axis_angle(R.quat_mul(R.quat_conj(ref["root_rot"]), z["root_rot"]))[1].max()
    assert root_err < ROT_TOL
    assert np.abs(ref["root_pos"] - z["root_pos"]).max() < POS_TOL
    assert np.abs(ref["body_pos"] - z["body_pos"]).max() < BODY_TOL
    out = capsys.readouterr().out
    assert "hinge residual" in out and "wrote" in out


@pytest.mark.parametrize("clip_name", ["humanoid3d_walk", "laikago_walk"])
def test_what_a_bvh_viewer_draws_is_the_clip(tmp_path, clip_name):
    """The file's own FK (what Blender draws), mapped y-up cm -> z-up m, lands on the skeleton's body positions."""
    out = tmp_path / "clip.bvh"
    assert main(["motion", "export", clip_name, "-o", str(out)]) == 0  # the suffix picks BVH
    m = bvh.read_bvh(out)
    src = load_clip(clip_name)
    skel, ref = src.character.skeleton(), export_arrays(src, 30.0)
    pos, _, ends = bvh.forward_kinematics(m)
    c_in = R.quat_conj(file_axes("y"))
    to_world = lambda p: R.quat_rotate(np.broadcast_to(c_in, (*p.shape[:-1], 4)), p) * 0.01  # noqa: E731
    bones = [skel.body_names.index(n) for n in m.joint_names]
    assert np.abs(to_world(pos) - ref["body_pos"][:, bones]).max() < BODY_TOL
    # Fixed leaf bodies (wrists, toes) are end sites at their body positions.
    fixed = [i for i, k in enumerate(skel.joint_kinds) if k == "fixed"]
    world_ends = to_world(ends)
    for i in fixed:
        assert np.abs(world_ends - ref["body_pos"][:, i : i + 1]).max(axis=(0, 2)).min() < BODY_TOL
    # y is up, in centimetres: the root's Yposition channel is its height.
    np.testing.assert_allclose(m.frames[:, 1] * 0.01, ref["root_pos"][:, 2], atol=1e-7)
    assert m.joints[0].channels[:3] == ("Xposition", "Yposition", "Zposition")
    assert m.frame_time == pytest.approx(1 / 30, abs=1e-15)


@pytest.mark.parametrize("factor", [1, 4])
def test_export_at_the_clips_rate_or_4x_imports_back_to_its_key_frames(tmp_path, factor):
    """walk's key frames are 0.033332 s apart; exported at that rate (or 4x, ~120 fps) and imported at it.

    The last key frame is left out: for a looping clip the library reads t = duration as the next
    cycle's first frame (frame 0 moved by the cycle's root offset), and the export samples it there.
    """
    src = load_clip("humanoid3d_walk")
    rate = 1.0 / float(src.frame_dt[0])
    assert np.ptp(src.frame_dt) == 0 and src.loop
    out, z = export_import(tmp_path, "humanoid3d_walk", ("--fps", repr(factor * rate)), ("--fps", repr(rate)))
    assert bvh.read_bvh(out).num_frames == 38 * factor + 1 and z["root_pos"].shape[0] == 39
    assert rotation_error(src.character.skeleton(), src.dof_pos[:-1], z["dof_pos"][:-1]) < ROT_TOL
    assert np.abs(src.root_pos[:-1] - z["root_pos"][:-1]).max() < POS_TOL


def test_z_up_metres_round_trip(tmp_path):
    src = load_clip("humanoid3d_run")
    ref = export_arrays(src, 30.0)
    out, z = export_import(tmp_path, "humanoid3d_run", ("--up", "z", "--scale", "1"), ("--up", "z", "--scale", "1"))
    m = bvh.read_bvh(out)
    np.testing.assert_allclose(m.frames[:, 2], ref["root_pos"][:, 2], atol=1e-6)  # Zposition is the height, metres
    assert rotation_error(src.character.skeleton(), ref["dof_pos"], z["dof_pos"]) < ROT_TOL
    assert np.abs(ref["body_pos"] - z["body_pos"]).max() < BODY_TOL


def test_wrong_up_axis_is_refused(tmp_path, capsys):
    out = tmp_path / "w.bvh"
    main(["motion", "export", "humanoid3d_walk", "-o", str(out)])
    assert main(["motion", "import", str(out), "-o", str(tmp_path / "w.npz"), "--up", "z"]) == 2
    err = capsys.readouterr().err
    assert "rest OFFSET points 90.0 degrees away from humanoid's" in err and "check --up" in err


def test_wrong_unit_warns_or_refuses(tmp_path, capsys):
    out = tmp_path / "w.bvh"
    main(["motion", "export", "humanoid3d_walk", "-o", str(out)])
    capsys.readouterr()
    # 148.9 cm read as metres: 100x the humanoid, garbage; refused, and nothing written
    assert main(["motion", "import", str(out), "-o", str(tmp_path / "w.npz"), "--scale", "1"]) == 2
    err = capsys.readouterr().err
    assert "the unit looks wrong" in err and "--scale 0.01" in err and "149 m across" in err
    assert "nothing was written" in err and not (tmp_path / "w.npz").exists()
    # 3x too large (inches read as centimetres would be 2.54x): a warning, the clip written
    assert main(["motion", "import", str(out), "-o", str(tmp_path / "w.npz"), "--scale", "0.03"]) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "the unit looks wrong" in err and "4.47 m across" in err
    assert main(["motion", "import", str(out), "-o", str(tmp_path / "w.npz")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_hinge_residual_is_reported(tmp_path, capsys):
    """A knee bent 5 degrees off its axis keeps its angle about the axis and reports 5 degrees dropped."""
    out = tmp_path / "w.bvh"
    main(["motion", "export", "humanoid3d_walk", "-o", str(out)])
    m = bvh.read_bvh(out)
    knee = m.joint_names.index("right_knee")
    assert m.joints[knee].channels == ("Zrotation", "Xrotation", "Yrotation")  # the knee's axis is the file's z
    frames = m.frames.copy()
    frames[:, m.channel_starts[knee] + 1] += 5.0
    bent = bvh.BVHMotion(m.joints, m.end_sites, m.frame_time, frames, str(out))
    spec = load_clip("humanoid3d_walk").character
    clip, report = bvh_to_clip(bent, spec)
    ref, _ = bvh_to_clip(m, spec)
    assert report.hinge_residual_deg["right_knee"] == pytest.approx(5.0, abs=1e-5)
    assert report.hinge_residual_deg["left_knee"] < 1e-5
    np.testing.assert_allclose(clip.dof_pos, ref.dof_pos, atol=1e-7)
    bvh.write_bvh(out, bent)
    assert main(["motion", "import", str(out), "-o", str(tmp_path / "w.npz")]) == 0
    assert "right_knee 5" in capsys.readouterr().out


def test_position_channels_of_inner_bones_are_ignored_with_a_warning():
    src = load_clip("humanoid3d_walk")
    ref = export_arrays(src, 30.0)
    from ampkit.motion.skeleton_map import clip_to_bvh

    m = clip_to_bvh(src.character, ref["root_pos"], ref["root_rot"], ref["dof_pos"], 1 / 30)
    chest = m.joint_names.index("chest")
    joints = list(m.joints)
    joints[chest] = bvh.BVHJoint(
        "chest",
        0,
        m.joints[chest].offset,
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
    )
    at = m.channel_starts[chest]
    moving = m.joints[chest].offset + np.array([0.0, 2.0, 0.0]) * np.sin(np.arange(m.num_frames))[:, None]
    frames = np.concatenate((m.frames[:, :at], moving, m.frames[:, at:]), axis=1)
    with pytest.warns(UserWarning, match="position channels of bone 'chest' are ignored"):
        clip, _ = bvh_to_clip(bvh.BVHMotion(tuple(joints), m.end_sites, m.frame_time, frames), src.character)
    assert rotation_error(src.character.skeleton(), ref["dof_pos"], clip.dof_pos) < ROT_TOL


def _import_with_a_renamed_bone(tmp_path, capsys, clip: str, old: str, new: str) -> str:
    """Export ``clip`` as BVH, rename bone ``old`` to ``new`` in it, import it (refused: exit 2); stderr."""
    out = tmp_path / "x.bvh"
    main(["motion", "export", clip, "-o", str(out)])
    (tmp_path / "r.bvh").write_text(out.read_text().replace(f"JOINT {old}", f"JOINT {new}"))
    assert main(["motion", "import", str(tmp_path / "r.bvh"), "-o", str(tmp_path / "r.npz")]) == 2
    return capsys.readouterr().err


def test_other_skeleton_lists_the_unmatched_bones(tmp_path, capsys):
    err = _import_with_a_renamed_bone(tmp_path, capsys, "humanoid3d_walk", "left_elbow", "LeftForeArm")
    assert "r.bvh: the BVH skeleton is not humanoid's" in err
    assert "Bones in the file that humanoid lacks: ['LeftForeArm']" in err
    assert "humanoid bones missing from the file: ['left_elbow']" in err
    assert "rename those bones, or retarget the file with `ampkit motion import FILE --map MAP.toml`" in err


def test_a_quadruped_file_with_a_renamed_bone_is_named_as_the_quadrupeds(tmp_path, capsys):
    # one renamed bone: no character names every bone; the laikago names most, so the error is about it
    err = _import_with_a_renamed_bone(tmp_path, capsys, "laikago_walk", "FR_lower_leg", "FR_knee")
    assert "r.bvh: the BVH skeleton is not laikago's" in err
    assert "Bones in the file that laikago lacks: ['FR_knee']" in err


def test_a_bone_under_another_parent_is_refused():
    src = load_clip("humanoid3d_walk")
    ref = export_arrays(src, 30.0)
    from ampkit.motion.skeleton_map import clip_to_bvh

    m = clip_to_bvh(src.character, ref["root_pos"], ref["root_rot"], ref["dof_pos"], 1 / 30)
    neck = m.joint_names.index("neck")
    joints = list(m.joints)
    joints[neck] = bvh.BVHJoint("neck", 0, m.joints[neck].offset, m.joints[neck].channels, line=12)
    moved = bvh.BVHMotion(tuple(joints), m.end_sites, m.frame_time, m.frames, "moved.bvh")
    with pytest.raises(
        MotionDataError, match=r"moved\.bvh: line 12: bone 'neck' hangs from root in the file but from chest"
    ):
        bvh_to_clip(moved, src.character)


def test_character_is_inferred_from_the_bone_names(tmp_path, capsys):
    out, z = export_import(tmp_path, "laikago_walk")
    assert str(z["character"]) == "laikago"


def test_bad_file_is_a_clean_cli_error(tmp_path, capsys):
    p = tmp_path / "cut.bvh"
    main(["motion", "export", "humanoid3d_walk", "-o", str(p)])
    p.write_text("\n".join(p.read_text().splitlines()[:-3]) + "\n")
    capsys.readouterr()
    assert main(["motion", "import", str(p), "-o", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert "cut.bvh: line" in err and "ends after 36 frames, but field 'Frames'" in err and "declares 39" in err
    assert not (tmp_path / "x.npz").exists()


def test_export_flag_errors(tmp_path, capsys):
    assert main(["motion", "export", "humanoid3d_walk", "-o", str(tmp_path / "w.npz"), "--scale", "1"]) == 2
    assert "--scale and --up apply to --format bvh only" in capsys.readouterr().err
    assert main(["motion", "import", "x.bvh", "-o", str(tmp_path / "w.npz"), "--character", "robot"]) == 2
    assert "--character 'robot' is unknown" in capsys.readouterr().err


def test_a_cycle_imports_as_a_loop_when_told(tmp_path, capsys):
    out = tmp_path / "w.bvh"
    main(["motion", "export", "humanoid3d_walk", "-o", str(out)])
    for flag, want in (((), "none"), (("--loop",), "wrap")):  # BVH has no loop flag: never guessed
        npz = tmp_path / f"w{len(flag)}.npz"
        assert main(["motion", "import", str(out), "-o", str(npz), *flag]) == 0
        capsys.readouterr()
        assert main(["motion", "info", str(npz), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["loop"] == want
