"""Per-character facts that the motion layer needs: where the URDF is and how clips map onto it.

This module is the one place where a character's source conventions (pybullet's y-up,
``globalScaling``, clip quaternion order, joint signs) are turned into ampkit's z-up metres.
It imports neither MuJoCo nor pybullet's simulator.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ampkit.errors import ConfigError
from ampkit.motion.skeleton import Skeleton, skeleton_from_urdf

#: Environment variable naming a copy of ``pybullet_data`` (where pybullet has no wheel, e.g. Python 3.12).
DATA_ENV = "AMPKIT_PYBULLET_DATA"


def pybullet_data_path() -> Path:
    """The folder of clips and URDFs: ``$AMPKIT_PYBULLET_DATA`` if set, else the installed ``pybullet_data``.

    Raises:
        FileNotFoundError: the variable names no folder, or neither is there (the message says how to fix it).
    """
    import importlib.util
    import os

    override = os.environ.get(DATA_ENV, "")
    if override:
        p = Path(override)
        if not p.is_dir():
            raise FileNotFoundError(f"${DATA_ENV}={override}: no such folder (point it at a copy of pybullet_data)")
        return p
    spec = importlib.util.find_spec("pybullet_data")
    if spec is None or spec.origin is None:
        raise FileNotFoundError(
            "pybullet_data is not installed: `pip install pybullet` ships the clips and URDFs, or set "
            f"${DATA_ENV} to a copy of its folder"
        )
    return Path(spec.origin).parent


@dataclass(frozen=True)
class JointPD:
    """PD servo parameters of one actuated joint: ``tau = kp * err - kd * vel``, clipped to ``torque_limit``."""

    joint: str
    """URDF joint name."""
    kp: float
    """Stiffness in N m / rad."""
    kd: float
    """Damping in N m s / rad."""
    torque_limit: float
    """Largest torque in N m (the norm of the torque for a ball joint under the default orientation servo;
    per axis under ``MJCFConfig.ball_actuator = "position3"``)."""

    def __post_init__(self) -> None:
        if not (self.kp > 0 and self.kd >= 0 and self.torque_limit > 0):
            raise ConfigError(f"JointPD {self.joint!r}: need kp > 0, kd >= 0 and torque_limit > 0, got {self}")


@dataclass(frozen=True)
class CharacterSpec:
    """How a character's URDF and its motion clips map into ampkit's z-up metres."""

    name: str
    """Registry name, e.g. ``humanoid``."""
    urdf: str
    """URDF path, relative to ``pybullet_data`` or absolute."""
    root_link: str
    """The link that carries the free root joint."""
    scale: float
    """Length scale of the URDF (pybullet's ``globalScaling``)."""
    up_rotation: tuple[float, float, float, float]
    """Rotation (w, x, y, z) from the clip's world to ampkit's z-up world (root position and rotation)."""
    clip_quat_order: str
    """Order of the root quaternion in clip files: ``wxyz`` or ``xyzw``."""
    clip_joints: tuple[str, ...]
    """URDF joint names in the order that clip frames store them."""
    clip_hinge_sign: tuple[float, ...]
    """Per clip joint: multiplies a hinge angle from the clip (1 for ball joints)."""
    clip_hinge_offset: tuple[float, ...]
    """Per clip joint: added to a hinge angle from the clip after the sign (0 for ball joints)."""
    heading_offset: tuple[float, float, float, float]
    """Rotation from an x-forward, z-up frame to the root link frame (``root_rot * heading_offset`` is canonical)."""
    key_bodies: tuple[str, ...]
    """Bodies whose positions enter AMP features (hands, feet, head)."""
    foot_bodies: tuple[str, ...]
    """Bodies that may touch the ground without ending an episode."""
    clip_root_is_inertial: bool = False
    """Clip root positions are the root link's centre of mass (pybullet's base frame), not its origin."""
    clip_glob: str = ""
    """Glob, relative to ``pybullet_data``, of the clips shipped for this character."""
    pd_gains: tuple[JointPD, ...] = ()
    """PD gains and torque limits, one per joint with DoF (any order); the simulator needs every one."""
    inertia_from_shapes: bool = False
    """The URDF's inertia tensors are placeholders: compute them from the collision shapes at the URDF mass."""

    def pd_for(self, joint: str) -> JointPD:
        """The PD parameters of a joint; raises a ConfigError naming the joint if there are none."""
        for g in self.pd_gains:
            if g.joint == joint:
                return g
        raise ConfigError(f"character {self.name!r}: no pd_gains entry for joint {joint!r}; add a JointPD for it")

    @property
    def urdf_path(self) -> Path:
        """Absolute path of the URDF."""
        p = Path(self.urdf)
        return p if p.is_absolute() else pybullet_data_path() / p

    def skeleton(self) -> Skeleton:
        """The kinematic tree (cached per character and URDF file version: an edited URDF is read again)."""
        try:
            st = self.urdf_path.stat()
            stamp = (st.st_mtime_ns, st.st_size)
        except OSError:
            stamp = (0, 0)  # the reader raises its own error for a missing file
        return _skeleton(self, stamp)

    def clip_hinge_transform(self) -> tuple[np.ndarray, np.ndarray]:
        """``(sign [n], offset [n])`` per clip joint, as arrays."""
        return np.asarray(self.clip_hinge_sign, dtype=np.float64), np.asarray(self.clip_hinge_offset, dtype=np.float64)


@functools.lru_cache(maxsize=16)
def _skeleton(spec: CharacterSpec, stamp: tuple[int, int]) -> Skeleton:
    """``spec``'s tree; ``stamp`` (the URDF's mtime in ns and size) only keys the cache."""
    del stamp
    return skeleton_from_urdf(spec.urdf_path, root=spec.root_link, scale=spec.scale)


def link_from_inertial(spec: CharacterSpec, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The root link's pose ``(pos [T, 3], rot [T, 4] w, x, y, z)`` from its inertial frame's (pybullet's base pose).

    The inertial frame is the link frame times the URDF's ``<inertial><origin>``: undo its rotation, then
    its offset. An origin without rotation (the Laikago's) leaves ``rot`` as it is, bit for bit.
    """
    from ampkit import rotations as R

    inertial = spec.skeleton().urdf.links[spec.root_link].com
    if np.any(inertial.rpy != 0):
        undo = np.broadcast_to(R.quat_conj(R.quat_from_rpy(inertial.rpy)), rot.shape)
        rot = R.quat_canonical(R.quat_normalize(R.quat_mul(rot, undo)))
    return pos - R.quat_rotate(rot, np.broadcast_to(inertial.xyz * spec.scale, pos.shape)), rot
