"""The Laikago quadruped of ``laikago_walk.txt``: pybullet's ``laikago/laikago_toes.urdf``."""

from __future__ import annotations

from ampkit.characters.spec import CharacterSpec, JointPD

_LEGS = ("FR", "FL", "RR", "RL")
#: Joint order of ``laikago_walk.txt`` frames: FR, FL, RR, RL x (hip, upper, lower).
LAIKAGO_CLIP_JOINTS = tuple(
    f"{leg}_{j}"
    for leg in _LEGS
    for j in ("hip_motor_2_chassis_joint", "upper_leg_2_hip_motor_joint", "lower_leg_2_upper_leg_joint")
)

# Chosen here by measurement (no source gives them): kp 300 holds the clip's first pose within 5 mm of sag
# (kp 100 sags 7 cm), stable at 1/600 s.
LAIKAGO_PD = tuple(JointPD(j, 300.0, 5.0, 40.0) for j in LAIKAGO_CLIP_JOINTS)

LAIKAGO = CharacterSpec(
    name="laikago",
    urdf="laikago/laikago_toes.urdf",
    root_link="chassis",
    scale=1.0,
    up_rotation=(1.0, 0.0, 0.0, 0.0),  # the clip is z-up already
    # Measured: read as w-first, the root would lie on its side; x, y, z, w stands it upright
    # (and is the order pybullet's own laikago example passes to resetBasePositionAndOrientation).
    clip_quat_order="xyzw",
    clip_joints=LAIKAGO_CLIP_JOINTS,
    # pybullet's laikago example: urdf_angle = direction * clip_angle + offset. (motion_imitation's dog
    # clips store URDF angles as they are: ampkit.motion.formats.dog_json reads them without these.)
    clip_hinge_sign=(-1.0, 1.0, 1.0, 1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    clip_hinge_offset=(0.0, -0.7, 0.7) * 4,
    # The chassis frame is y-up and faces +z with its right side on -x.
    heading_offset=(0.5, -0.5, -0.5, -0.5),
    key_bodies=("toeFR", "toeFL", "toeRR", "toeRL"),
    foot_bodies=("toeFR", "toeFL", "toeRR", "toeRL", "FR_lower_leg", "FL_lower_leg", "RR_lower_leg", "RL_lower_leg"),
    # pybullet's base position is the chassis inertial frame, which sits off the link origin.
    clip_root_is_inertial=True,
    clip_glob="data/motions/laikago_*.txt",
    # The URDF's inertias are all zero (MuJoCo rejects them); computed from the collision shapes instead.
    pd_gains=LAIKAGO_PD,
)


_A1_JOINTS = tuple(f"{leg}_{j}_joint" for leg in _LEGS for j in ("hip", "upper", "lower"))
# Unitree's own A1 servo settings as motion_imitation's A1 robot class uses them (kp 100, kd 1-2); the torque
# limits are the URDF's efforts (20 N m at the hips, 55 at thighs and calves).
A1_PD = tuple(JointPD(j, 100.0, 2.0, 20.0 if "_hip_" in j else 55.0) for j in _A1_JOINTS)

A1 = CharacterSpec(
    name="a1",
    urdf="a1/a1.urdf",
    root_link="trunk",
    scale=1.0,
    up_rotation=(1.0, 0.0, 0.0, 0.0),
    clip_quat_order="xyzw",
    clip_joints=_A1_JOINTS,
    clip_hinge_sign=(1.0,) * 12,
    clip_hinge_offset=(0.0,) * 12,
    heading_offset=(1.0, 0.0, 0.0, 0.0),  # the trunk frame faces +x, z up
    key_bodies=("FR_toe", "FL_toe", "RR_toe", "RL_toe"),
    foot_bodies=("FR_toe", "FL_toe", "RR_toe", "RL_toe", "FR_lower", "FL_lower", "RR_lower", "RL_lower"),
    pd_gains=A1_PD,
)
"""Unitree A1 (pybullet's ``a1/a1.urdf``): no clips of its own; it takes the Laikago's through retargeting."""
