"""Forward kinematics against pybullet's own: the same URDF, set to the same raw clip frame."""

import json

import numpy as np
import pybullet as p
import pybullet_data
import pytest
import torch

from ampkit import rotations as R
from ampkit.characters import HUMANOID, LAIKAGO
from ampkit.motion.clip import load_clip, resolve_clip

Y_UP_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # (x, y, z) -> (x, -z, y)


@pytest.fixture(scope="module")
def client():
    cid = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
    yield cid
    p.disconnect(cid)


def pybullet_link_positions(cid, body, frame, joints, quat_order, signs, offsets):
    """Set a raw DeepMimic frame on a pybullet body; return {link name: world link frame origin}."""
    frame = list(frame)
    pos = frame[1:4]
    q = list(np.asarray(frame[4:8]) / np.linalg.norm(frame[4:8]))  # some shipped clips hold non-unit quaternions
    orn = [q[1], q[2], q[3], q[0]] if quat_order == "wxyz" else list(q)
    p.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=cid)
    by_name = {
        p.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
        for j in range(p.getNumJoints(body, physicsClientId=cid))
    }
    col = 8
    for k, name in enumerate(joints):
        j = by_name[name]
        if p.getJointInfo(body, j, physicsClientId=cid)[2] == p.JOINT_SPHERICAL:
            w, x, y, z = np.asarray(frame[col : col + 4]) / np.linalg.norm(frame[col : col + 4])
            p.resetJointStateMultiDof(body, j, targetValue=[x, y, z, w], physicsClientId=cid)
            col += 4
        else:
            p.resetJointState(body, j, signs[k] * frame[col] + offsets[k], physicsClientId=cid)
            col += 1
    out = {}
    for j in range(p.getNumJoints(body, physicsClientId=cid)):
        link = p.getJointInfo(body, j, physicsClientId=cid)[12].decode()
        out[link] = np.array(p.getLinkState(body, j, computeForwardKinematics=True, physicsClientId=cid)[4])
    base = p.getBodyInfo(body, physicsClientId=cid)[0].decode()
    out[base] = np.array(pos)
    return out


@pytest.mark.parametrize(
    "clip_name", ["humanoid3d_walk", "humanoid3d_run", "humanoid3d_cartwheel", "humanoid3d_backflip"]
)
def test_humanoid_fk_matches_pybullet(client, clip_name):
    body = p.loadURDF("humanoid/humanoid.urdf", globalScaling=0.25, physicsClientId=client)
    raw = json.loads(resolve_clip(clip_name).read_text())["Frames"]
    clip = load_clip(clip_name)
    skel = HUMANOID.skeleton()
    bp, _ = skel.forward_kinematics(
        torch.tensor(clip.root_pos), torch.tensor(clip.root_rot), torch.tensor(clip.dof_pos)
    )
    ones = (1.0,) * 12
    zeros = (0.0,) * 12
    worst = 0.0
    for i in range(0, len(raw), max(1, len(raw) // 12)):
        links = pybullet_link_positions(client, body, raw[i], HUMANOID.clip_joints, "wxyz", ones, zeros)
        for b, name in enumerate(skel.body_names):
            expected = Y_UP_TO_Z_UP @ links[name]
            worst = max(worst, float(np.abs(bp[i, b].numpy() - expected).max()))
    p.removeBody(body, physicsClientId=client)
    assert worst < 1e-3, f"{clip_name}: worst body position error {worst * 1000:.3f} mm"


def test_laikago_fk_matches_pybullet(client):
    body = p.loadURDF("laikago/laikago_toes.urdf", physicsClientId=client)
    raw = json.loads(resolve_clip("laikago_walk").read_text())["Frames"]
    clip = load_clip("laikago_walk")
    skel = LAIKAGO.skeleton()
    bp, _ = skel.forward_kinematics(
        torch.tensor(clip.root_pos), torch.tensor(clip.root_rot), torch.tensor(clip.dof_pos)
    )
    worst = 0.0
    for i in range(len(raw)):
        links = pybullet_link_positions(
            client, body, raw[i], LAIKAGO.clip_joints, "xyzw", LAIKAGO.clip_hinge_sign, LAIKAGO.clip_hinge_offset
        )
        # pybullet's base position is the chassis centre of mass; compare the links below it.
        for b, name in enumerate(skel.body_names[1:], start=1):
            worst = max(worst, float(np.abs(bp[i, b].numpy() - links[name]).max()))
    assert worst < 1e-3, f"laikago: worst body position error {worst * 1000:.3f} mm"


def test_laikago_clip_stands_upright_with_toes_on_the_ground():
    clip = load_clip("laikago_walk")
    skel = LAIKAGO.skeleton()
    bp, _ = skel.forward_kinematics(
        torch.tensor(clip.root_pos), torch.tensor(clip.root_rot), torch.tensor(clip.dof_pos)
    )
    toes = [skel.body_index(n) for n in LAIKAGO.key_bodies]
    lowest = bp[:, toes, 2].min(dim=1).values
    assert (lowest < 0.06).all() and (lowest > 0.0).all()  # toe link origins sit one toe radius up
    assert (bp[:, 0, 2] > 0.35).all()  # the chassis is up, not lying on its side


def test_humanoid_clips_keep_the_sole_near_the_floor():
    # DESIGN section 6: on replay the lowest foot point stays within about 3 cm of the floor.
    skel = HUMANOID.skeleton()
    corners = []
    for name in HUMANOID.foot_bodies:
        box = skel.urdf.links[name].collisions[0]
        assert box.kind == "box"
        half = np.asarray(box.size) * HUMANOID.scale / 2
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        corners.append((skel.body_index(name), box.origin.xyz * HUMANOID.scale + signs * half))
    for name in ("humanoid3d_walk", "humanoid3d_run", "humanoid3d_jump", "humanoid3d_spinkick"):
        clip = load_clip(name)
        bp, br = skel.forward_kinematics(
            torch.tensor(clip.root_pos), torch.tensor(clip.root_rot), torch.tensor(clip.dof_pos)
        )
        lowest = (
            torch.stack(
                [
                    (bp[:, b, None, :] + R.quat_rotate(br[:, b, None, :], torch.tensor(c)))[..., 2].min(-1).values
                    for b, c in corners
                ]
            )
            .min(0)
            .values
        )  # [T] lowest sole corner per frame
        # Measured: the median frame's lowest sole point is within 1.2 cm of the floor for these
        # clips; single frames of run dip 7 cm (toe-strike penetration in the mocap itself).
        assert abs(lowest.median().item()) < 0.03, (name, lowest.median().item())
        assert lowest.min().item() > -0.08, (name, lowest.min().item())


def test_an_inertial_root_with_its_own_rotation_matches_pybullet(client, tmp_path):
    # pybullet's base pose is the inertial frame's, rotation included; the reader took the clip's root rotation
    # for the link's, right only where the inertial origin has no rpy (the Laikago's is 0 0 0)
    import re
    from dataclasses import replace

    src = LAIKAGO.urdf_path
    text = src.read_text().replace('<origin rpy="0 0 0" xyz="0 0.03 0.043794"/>',
                                   '<origin rpy="0.1 -0.2 0.3" xyz="0 0.03 0.043794"/>', 1)  # fmt: skip
    assert 'rpy="0.1 -0.2 0.3"' in text
    text = re.sub(r'filename="([^"/]+)"', lambda m: f'filename="{src.parent / m.group(1)}"', text)
    urdf = tmp_path / "tilted.urdf"
    urdf.write_text(text)
    spec = replace(LAIKAGO, name="tilted_dog", urdf=str(urdf), clip_glob="")
    path = resolve_clip("laikago_walk")
    clip = load_clip(path, spec)
    skel = spec.skeleton()
    bp, _ = skel.forward_kinematics(
        torch.tensor(clip.root_pos), torch.tensor(clip.root_rot), torch.tensor(clip.dof_pos)
    )
    body = p.loadURDF(str(urdf), physicsClientId=client)
    raw = json.loads(path.read_text())["Frames"]
    worst = 0.0
    for i in range(0, len(raw), 4):
        links = pybullet_link_positions(
            client, body, raw[i], LAIKAGO.clip_joints, "xyzw", LAIKAGO.clip_hinge_sign, LAIKAGO.clip_hinge_offset
        )
        for b, name in enumerate(skel.body_names[1:], start=1):
            worst = max(worst, float(np.abs(bp[i, b].numpy() - links[name]).max()))
    p.removeBody(body, physicsClientId=client)
    assert worst < 1e-3, f"worst body position error {worst * 1000:.3f} mm"
