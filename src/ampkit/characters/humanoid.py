"""The DeepMimic humanoid: pybullet's ``humanoid/humanoid.urdf`` (y-up, 4x size) in z-up metres."""

from __future__ import annotations

import math

from ampkit.characters.spec import CharacterSpec, JointPD

_S = math.sqrt(0.5)

#: Joint order of DeepMimic humanoid frames (after duration, root position, root rotation).
HUMANOID_CLIP_JOINTS = (
    "chest", "neck",
    "right_hip", "right_knee", "right_ankle", "right_shoulder", "right_elbow",
    "left_hip", "left_knee", "left_ankle", "left_shoulder", "left_elbow",
)  # fmt: skip

# DeepMimic's humanoid3d PD gains (kp, kd = kp / 10) and torque limits (N m), per joint kind.
_PD = {
    "chest": (1000.0, 100.0, 200.0),
    "neck": (100.0, 10.0, 50.0),
    "hip": (500.0, 50.0, 200.0),
    "knee": (500.0, 50.0, 150.0),
    "ankle": (400.0, 40.0, 90.0),
    "shoulder": (400.0, 40.0, 100.0),
    "elbow": (300.0, 30.0, 60.0),
}
HUMANOID_PD = tuple(JointPD(j, *_PD[j.split("_")[-1]]) for j in HUMANOID_CLIP_JOINTS)

HUMANOID = CharacterSpec(
    name="humanoid",
    urdf="humanoid/humanoid.urdf",
    root_link="root",
    scale=0.25,
    # pybullet's DeepMimic world is y-up: (x, y, z) -> (x, -z, y), i.e. q_x(+90 deg).
    up_rotation=(_S, _S, 0.0, 0.0),
    clip_quat_order="wxyz",
    clip_joints=HUMANOID_CLIP_JOINTS,
    clip_hinge_sign=(1.0,) * len(HUMANOID_CLIP_JOINTS),
    clip_hinge_offset=(0.0,) * len(HUMANOID_CLIP_JOINTS),
    # The root link is y-up and faces +x: undo q_x(+90 deg).
    heading_offset=(_S, -_S, 0.0, 0.0),
    key_bodies=("right_wrist", "left_wrist", "right_ankle", "left_ankle", "neck"),
    foot_bodies=("right_ankle", "left_ankle"),
    clip_glob="data/motions/humanoid3d_*.txt",
    pd_gains=HUMANOID_PD,
    # Every URDF inertia is a 0.1 placeholder; pybullet recomputes them from the shapes too.
    inertia_from_shapes=True,
)
