"""MJCF generation: inertia formulas, mesh reading, bounds, actuators, and the skeleton <-> qpos/qvel/ctrl map."""

import math
import re
import struct

import mujoco
import numpy as np
import pytest
import torch

from ampkit import rotations as R
from ampkit.characters import HUMANOID, LAIKAGO, get_character
from ampkit.characters.mjcf import MJCFConfig, build_mjcf, load_model, mesh_vertices, shape_inertia, solid_inertia
from ampkit.characters.spec import JointPD
from ampkit.errors import ConfigError
from ampkit.sim.state_map import StateMap


def test_solid_inertia_hand_values() -> None:
    v, d = solid_inertia("sphere", (0.5,))
    assert v == pytest.approx(4 / 3 * math.pi * 0.125)
    np.testing.assert_allclose(d, [0.1, 0.1, 0.1])  # 2/5 r^2
    v, d = solid_inertia("box", (1.0, 2.0, 3.0))
    assert v == 6.0
    np.testing.assert_allclose(d, [13 / 12, 10 / 12, 5 / 12])
    v, d = solid_inertia("cylinder", (1.0, 2.0))
    np.testing.assert_allclose(d, [7 / 12, 7 / 12, 0.5])
    # A capsule of zero length is a sphere.
    _, d = solid_inertia("capsule", (0.3, 0.0))
    np.testing.assert_allclose(d, [0.4 * 0.09] * 3)


def test_capsule_and_box_match_mujocos_own_inference() -> None:
    """MuJoCo's compiler (inertiafromgeom) is the independent reference for the primitives."""
    xml = """<mujoco><worldbody>
      <body name="c"><freejoint/><geom type="capsule" size="0.055 0.15" mass="4.5"/></body>
      <body name="b" pos="1 0 0"><freejoint/><geom type="box" size="0.1 0.2 0.3" mass="2"/></body>
      <body name="y" pos="2 0 0"><freejoint/><geom type="cylinder" size="0.1 0.4" mass="3"/></body>
    </worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    for body, kind, size, mass in (
        ("c", "capsule", (0.055, 0.3), 4.5),
        ("b", "box", (0.2, 0.4, 0.6), 2.0),
        ("y", "cylinder", (0.1, 0.8), 3.0),
    ):
        _, diag = solid_inertia(kind, size)
        np.testing.assert_allclose(np.sort(mass * diag), np.sort(m.body(body).inertia), rtol=1e-10)


def test_shape_inertia_parallel_axis_and_rotation() -> None:
    com = np.zeros(3)
    # Sphere of mass 2, radius 0.5, centred 1 m along x: Ixx = 2/5 m r^2, Iyy = Izz = that + m d^2.
    i = shape_inertia([("sphere", (0.5,), np.array([1.0, 0, 0]), np.array([1.0, 0, 0, 0]))], 2.0, com)
    np.testing.assert_allclose(np.diag(i), [0.2, 2.2, 2.2])
    # A box turned 90 deg about z swaps its x and y moments.
    q = R.quat_from_axis_angle(np.array([0.0, 0, 1]), np.array(math.pi / 2))
    i = shape_inertia([("box", (1.0, 2.0, 3.0), np.zeros(3), q)], 12.0, com)
    np.testing.assert_allclose(i, np.diag([10.0, 13.0, 5.0]), atol=1e-12)


def test_humanoid_inertia_equals_mujoco_inferred_from_the_same_geoms() -> None:
    """Drop our <inertial> elements, give each geom the link mass, let MuJoCo infer: same model."""
    xml = build_mjcf(HUMANOID)
    masses = {
        b.split('"')[1]: float(re.search(r'mass="([^"]+)"', b).group(1))
        for b in re.findall(r'<body name="[^"]+".*?<inertial[^>]+>', xml, re.S)
    }
    inferred = re.sub(r"<inertial [^>]+/>", "", xml).replace('inertiafromgeom="false"', 'inertiafromgeom="true"')
    for body, mass in masses.items():
        inferred = inferred.replace(f'name="{body}_geom0"', f'name="{body}_geom0" mass="{mass!r}"')
    ours, ref = mujoco.MjModel.from_xml_string(xml), mujoco.MjModel.from_xml_string(inferred)
    np.testing.assert_allclose(ours.body_mass, ref.body_mass, rtol=1e-12)
    np.testing.assert_allclose(ours.body_ipos, ref.body_ipos, atol=1e-12)
    np.testing.assert_allclose(np.sort(ours.body_inertia, 1), np.sort(ref.body_inertia, 1), rtol=1e-9)
    assert ours.body_mass.sum() == pytest.approx(45.0)
    # The 0.1 placeholders are gone: the foot is far lighter to turn than 0.1 kg m^2.
    assert ours.body("right_ankle").inertia.max() < 0.01


def test_laikago_compiles_with_bounded_positive_inertia() -> None:
    m = load_model(LAIKAGO)
    urdf_mass = sum(
        link.mass for link in LAIKAGO.skeleton().urdf.links.values() if link.name in LAIKAGO.skeleton().body_names
    )
    assert m.body_mass.sum() == pytest.approx(urdf_mass)
    assert (m.body_inertia[1:] >= MJCFConfig().min_inertia).all()
    # The chassis: a 13.7 kg box-shaped hull about 0.6 m long, so Ixx..Izz lie near 0.1-0.6 kg m^2.
    assert 0.05 < m.body("chassis").inertia.min() < m.body("chassis").inertia.max() < 1.0


def test_mesh_vertices_binary_ascii_obj(tmp_path) -> None:
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 3]], dtype=np.float32)
    binary = b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<3f", 0, 0, 1) + tri.tobytes() + b"\0\0"
    (tmp_path / "t.stl").write_bytes(binary)
    ascii_stl = "solid t\nfacet normal 0 0 1\nouter loop\n" + "".join(f"vertex {a} {b} {c}\n" for a, b, c in tri)
    (tmp_path / "a.stl").write_text(ascii_stl + "endloop\nendfacet\nendsolid t\n")
    (tmp_path / "t.obj").write_text("# x\n" + "".join(f"v {a} {b} {c}\n" for a, b, c in tri) + "f 1 2 3\n")
    for name in ("t.stl", "a.stl", "t.obj"):
        np.testing.assert_array_equal(mesh_vertices(tmp_path / name), tri)


def test_actuators_gains_limits_and_joint_ranges() -> None:
    m = load_model(HUMANOID)
    assert m.nu == 28 and m.nbody == 16 and m.nq == 7 + 8 * 4 + 4 and m.nv == 6 + 28
    knee = m.actuator("pd_right_knee")
    assert knee.gainprm[0] == 500.0 and knee.biasprm[1] == -500.0 and knee.biasprm[2] == -50.0
    np.testing.assert_array_equal(knee.forcerange, [-150.0, 150.0])
    np.testing.assert_allclose(m.joint("right_knee").range, [-3.14, 0.0])
    np.testing.assert_allclose(m.joint("left_elbow").range, [0.0, 3.14])
    chest = m.actuator("pd_chest")
    assert int(m.actuator_ctrlnum[chest.id]) == 3 and chest.forcerange[1] == 200.0
    m3 = load_model(HUMANOID, MJCFConfig(ball_actuator="position3"))
    assert m3.nu == 28 and m3.actuator_trnid.shape[0] == 8 * 3 + 4
    assert m.opt.timestep == pytest.approx(1 / 600)
    # Standing in the default pose, the feet rest on the floor.
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert 0.85 < d.qpos[2] < 0.91
    assert min(mujoco.mj_geomDistance(m, d, 0, g, 1.0, None) for g in range(1, m.ngeom)) == pytest.approx(0, abs=1e-6)


def test_config_and_gain_errors() -> None:
    with pytest.raises(ConfigError, match="ball_actuator"):
        MJCFConfig(ball_actuator="motor")
    with pytest.raises(ConfigError, match="timestep"):
        MJCFConfig(timestep=0)
    with pytest.raises(ConfigError, match="kp > 0"):
        JointPD("x", kp=-1, kd=1, torque_limit=1)
    import dataclasses

    broken = dataclasses.replace(HUMANOID, pd_gains=HUMANOID.pd_gains[1:])
    with pytest.raises(ConfigError, match="chest"):
        build_mjcf(broken)


@pytest.mark.parametrize("name", ["humanoid", "laikago"])
def test_state_map_round_trip_and_frames(name: str) -> None:
    spec = get_character(name)
    skel = spec.skeleton()
    m = load_model(spec)
    smap = StateMap(skel, m)
    rng = np.random.default_rng(0)
    b = 7
    root_pos = rng.normal(size=(b, 3))
    root_rot = R.quat_normalize(rng.normal(size=(b, 4)))
    dof = rng.uniform(-1.0, 1.0, size=(b, skel.num_dof))  # exp maps with angle < pi: unique
    ang = rng.normal(size=(b, 3))
    dof_vel = rng.normal(size=(b, skel.num_dof))
    qpos = smap.qpos(root_pos, root_rot, dof)
    p, q, d = (x.numpy() for x in smap.root_and_dofs(qpos))
    np.testing.assert_allclose(p, root_pos)
    np.testing.assert_allclose(np.abs((q * root_rot).sum(-1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(d, dof, atol=1e-12)
    qvel = smap.qvel(root_rot, root_pos, ang, dof_vel)
    lin, ang2, dv = (x.numpy() for x in smap.velocities(torch.as_tensor(root_rot), qvel))
    np.testing.assert_allclose(ang2, ang, atol=1e-12)
    np.testing.assert_allclose(dv, dof_vel)
    np.testing.assert_allclose(lin, root_pos)
    # MuJoCo's free joint keeps the angular velocity in the root frame: check with a 90 deg turn about z.
    quarter = np.array([[math.sqrt(0.5), 0, 0, math.sqrt(0.5)]])
    v = smap.qvel(quarter, np.zeros((1, 3)), np.array([[1.0, 0, 0]]), np.zeros((1, skel.num_dof)))
    np.testing.assert_allclose(v[0, 3:6], [0, -1, 0], atol=1e-12)
    # MuJoCo's own kinematics agree with the map on a random pose (parity beyond clip poses).
    data = mujoco.MjData(m)
    data.qpos[:] = qpos[0]
    mujoco.mj_kinematics(m, data)
    fk, _ = skel.forward_kinematics(
        torch.as_tensor(root_pos[:1]), torch.as_tensor(root_rot[:1]), torch.as_tensor(dof[:1])
    )
    np.testing.assert_allclose(data.xpos[smap.body_ids], fk[0].numpy(), atol=1e-12)


def test_ctrl_map_puts_each_target_on_its_actuator() -> None:
    m = load_model(HUMANOID)
    skel = HUMANOID.skeleton()
    smap = StateMap(skel, m)
    targets = np.arange(skel.num_dof, dtype=np.float64)[None] + 1
    ctrl = smap.ctrl(targets)[0]
    for body, kind, off in zip(skel.body_names, skel.joint_kinds, skel.dof_offsets, strict=True):
        if kind not in ("ball", "hinge"):
            continue
        act = m.actuator(f"pd_{skel.joint_names[skel.body_index(body)]}")
        adr, n = int(m.actuator_ctrladr[act.id]), int(m.actuator_ctrlnum[act.id])
        np.testing.assert_array_equal(ctrl[adr : adr + n], targets[0, off : off + n])
    assert sorted(ctrl) == sorted(targets[0])


def test_cli_sim_mjcf_writes_a_model_that_compiles(tmp_path, capsys) -> None:
    from ampkit.cli import main

    out = tmp_path / "laikago.xml"
    assert main(["sim", "mjcf", "laikago", "--out", str(out)]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    ref = load_model(LAIKAGO)
    assert m.nbody == ref.nbody and m.nu == ref.nu
    np.testing.assert_array_equal(m.qpos0, ref.qpos0)
    assert '"nu": 12' in capsys.readouterr().out
    assert main(["sim", "mjcf", "robot"]) == 2


def test_visual_geoms_draw_the_urdf_meshes_and_leave_the_physics_alone() -> None:
    """The Laikago's chassis visual is pybullet's ``chassis.obj`` (9,122 triangles, counted from its ``f``
    lines); its collision mesh, a convex decomposition, draws as 48 faces. With visuals the collision shapes
    of drawn links go to the hidden group 3, the toes (visual: a sphere of radius 0) keep theirs in group 0,
    and a second of falling and PD motion is bit for bit the same as without them."""
    obj = LAIKAGO.urdf_path.parent / "chassis.obj"
    triangles = sum(len(ln.split()) - 3 for ln in obj.read_text().splitlines() if ln.startswith("f "))
    plain = load_model(LAIKAGO, MJCFConfig(contact_sensors=False))
    drawn = load_model(LAIKAGO, MJCFConfig(contact_sensors=False, visual_geoms=True))
    mesh = mujoco.mj_name2id(drawn, mujoco.mjtObj.mjOBJ_MESH, "visual_chassis")
    assert drawn.mesh_facenum[mesh] == triangles == 9122
    geom = {mujoco.mj_id2name(drawn, mujoco.mjtObj.mjOBJ_GEOM, g): g for g in range(drawn.ngeom)}
    assert drawn.geom_group[geom["chassis_visual0"]] == 1 and drawn.geom_group[geom["chassis_geom0"]] == 3
    assert drawn.geom_contype[geom["chassis_visual0"]] == 0 and drawn.geom_conaffinity[geom["chassis_visual0"]] == 0
    assert drawn.geom_group[geom["toeFR_geom0"]] == 0 and "toeFR_visual0" not in geom
    assert drawn.ngeom == plain.ngeom + 13  # chassis + 4 x (hip motor, upper leg, lower leg)
    np.testing.assert_array_equal(drawn.body_mass, plain.body_mass)
    runs = []
    for m in (plain, drawn):
        d = mujoco.MjData(m)
        d.qpos[2] = 0.6
        d.ctrl[:] = 0.3
        mujoco.mj_step(m, d, nstep=600)
        runs.append(d.qpos.copy())
    assert runs[0][2] < 0.5 and np.abs(runs[0][7:] - 0.3).max() < 0.3  # it fell and the joints moved to 0.3
    np.testing.assert_array_equal(runs[0], runs[1])


def test_meshes_of_one_file_name_in_two_folders_become_two_assets(tmp_path):
    # left/hip.obj and right/hip.obj were both asset "mesh_hip": every geom got the last file
    import numpy as np

    from ampkit.characters.mjcf import _geom_xml
    from ampkit.motion.urdf import Geometry, Origin

    at = Origin(np.zeros(3), np.zeros(3))
    assets = {}
    for side in ("left", "right", "left"):
        _geom_xml(f"{side}_geom", Geometry("mesh", at, (), f"{side}/hip.obj"), 1.0, tmp_path, 0.8, assets)
    assert assets == {"mesh_hip": tmp_path / "left/hip.obj", "mesh_hip_2": tmp_path / "right/hip.obj"}
    xml = _geom_xml("r", Geometry("mesh", at, (), "right/hip.obj"), 1.0, tmp_path, 0.8, assets)
    assert 'mesh="mesh_hip_2"' in xml and len(assets) == 2
