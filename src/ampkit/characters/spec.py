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

from ampkit.motion.skeleton import Skeleton, skeleton_from_urdf


def pybullet_data_path() -> Path:
    """The folder of data files that the installed ``pybullet`` wheel ships."""
    import importlib.util

    spec = importlib.util.find_spec("pybullet_data")
    if spec is None or spec.origin is None:
        raise FileNotFoundError("pybullet_data is not installed: `pip install pybullet` ships the clips and URDFs")
    return Path(spec.origin).parent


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
    """Rotation (w, x, y, z) from the clip's world frame to ampkit's z-up world; applied to root position and rotation."""
    clip_quat_order: str
    """Order of the root quaternion in clip files: ``wxyz`` or ``xyzw``."""
    clip_joints: tuple[str, ...]
    """URDF joint names in the order that clip frames store them."""
    clip_hinge_sign: tuple[float, ...]
    """Per clip joint: multiplies a hinge angle from the clip (1 for ball joints)."""
    clip_hinge_offset: tuple[float, ...]
    """Per clip joint: added to a hinge angle from the clip after the sign (0 for ball joints)."""
    heading_offset: tuple[float, float, float, float]
    """Rotation from an x-forward, z-up frame to the root link frame: ``root_rot * heading_offset`` faces +x when upright."""
    key_bodies: tuple[str, ...]
    """Bodies whose positions enter AMP features (hands, feet, head)."""
    foot_bodies: tuple[str, ...]
    """Bodies that may touch the ground without ending an episode."""
    clip_root_is_inertial: bool = False
    """Clip root positions are the root link's centre of mass (pybullet's base frame), not its origin."""
    clip_glob: str = ""
    """Glob, relative to ``pybullet_data``, of the clips shipped for this character."""

    @property
    def urdf_path(self) -> Path:
        """Absolute path of the URDF."""
        p = Path(self.urdf)
        return p if p.is_absolute() else pybullet_data_path() / p

    def skeleton(self) -> Skeleton:
        """The kinematic tree (cached per character)."""
        return _skeleton(self)

    def clip_hinge_transform(self) -> tuple[np.ndarray, np.ndarray]:
        """``(sign [n], offset [n])`` per clip joint, as arrays."""
        return np.asarray(self.clip_hinge_sign, dtype=np.float64), np.asarray(self.clip_hinge_offset, dtype=np.float64)


@functools.lru_cache(maxsize=16)
def _skeleton(spec: CharacterSpec) -> Skeleton:
    return skeleton_from_urdf(spec.urdf_path, root=spec.root_link, scale=spec.scale)
