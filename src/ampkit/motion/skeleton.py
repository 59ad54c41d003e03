"""Kinematic trees built from URDFs, with batched forward kinematics in torch.

A :class:`Skeleton` is a tree of bodies below one root link. Each non-root body hangs from
its parent by a ``ball`` (3 DoF, exponential map), ``hinge`` (1 DoF, angle about an axis)
or ``fixed`` joint. The DoF vector ``dof_pos [B, ndof]`` concatenates the bodies' joint
coordinates in body order; it is the layout of the motion layer and of MuJoCo's ``qpos``
after the free root (with ball joints as exponential maps instead of quaternions).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ampkit import rotations as R
from ampkit.errors import MotionDataError
from ampkit.motion.urdf import URDFModel, load_urdf

_JOINT_KIND = {"spherical": "ball", "revolute": "hinge", "continuous": "hinge", "fixed": "fixed"}
_NDOF = {"ball": 3, "hinge": 1, "fixed": 0, "free": 0}


@dataclass(frozen=True)
class Skeleton:
    """A kinematic tree. Arrays are numpy float64; FK casts them to the input's dtype."""

    body_names: tuple[str, ...]
    """Link names, parents before children; ``body_names[0]`` is the root."""
    parents: tuple[int, ...]
    """Index of each body's parent (``-1`` for the root)."""
    joint_names: tuple[str, ...]
    """Name of the joint above each body (the root's is ``"root"``)."""
    joint_kinds: tuple[str, ...]
    """``free`` (root), ``ball``, ``hinge`` or ``fixed``, per body."""
    local_pos: np.ndarray
    """``[nbody, 3]`` joint origin in the parent frame, in metres (URDF scale applied)."""
    local_rot: np.ndarray
    """``[nbody, 4]`` joint origin rotation in the parent frame (w, x, y, z)."""
    hinge_axis: np.ndarray
    """``[nbody, 3]`` hinge axes in the body frame (unused for other kinds)."""
    dof_lower: np.ndarray
    """``[ndof]`` lower joint limits (``-inf`` for ball joints and unlimited hinges)."""
    dof_upper: np.ndarray
    """``[ndof]`` upper joint limits."""
    urdf: URDFModel
    """The parsed URDF this was built from (for model builders)."""
    scale: float
    """Length scale applied to the URDF."""

    @property
    def num_bodies(self) -> int:
        """Number of bodies, root included."""
        return len(self.body_names)

    @property
    def dof_counts(self) -> tuple[int, ...]:
        """DoF of the joint above each body."""
        return tuple(_NDOF[k] for k in self.joint_kinds)

    @property
    def dof_offsets(self) -> tuple[int, ...]:
        """Start of each body's joint coordinates in the DoF vector."""
        return tuple(int(x) for x in np.cumsum((0, *self.dof_counts))[:-1])

    @property
    def num_dof(self) -> int:
        """Length of the DoF vector (root excluded)."""
        return sum(self.dof_counts)

    @property
    def dof_joint_names(self) -> tuple[str, ...]:
        """Names of the joints that have DoF, in DoF order."""
        return tuple(n for n, c in zip(self.joint_names, self.dof_counts, strict=True) if c > 0)

    def body_index(self, name: str) -> int:
        """Index of a body by link name; raises a KeyError that lists the names."""
        try:
            return self.body_names.index(name)
        except ValueError:
            raise KeyError(f"no body {name!r}; bodies are {list(self.body_names)}") from None

    def joint_quats(self, dof_pos: torch.Tensor, include_ball: bool = True) -> torch.Tensor:
        """Local joint rotations (identity for root and fixed joints).

        Args:
            dof_pos: ``[B, ndof]`` joint coordinates.
            include_ball: if False, leave ball joints at identity (for callers that fill them).

        Returns:
            ``[B, nbody, 4]`` rotation of each body relative to its joint origin frame.
        """
        b = dof_pos.shape[0]
        out = dof_pos.new_zeros(b, self.num_bodies, 4)
        out[..., 0] = 1.0
        axes = torch.as_tensor(self.hinge_axis, dtype=dof_pos.dtype, device=dof_pos.device)
        for i, (kind, off) in enumerate(zip(self.joint_kinds, self.dof_offsets, strict=True)):
            if kind == "ball" and include_ball:
                out[:, i] = R.exp_map_to_quat(dof_pos[:, off : off + 3])
            elif kind == "hinge":
                out[:, i] = R.quat_from_axis_angle(axes[i].expand(b, 3), dof_pos[:, off])
        return out

    def dof_from_joint_quats(self, joint_rot: torch.Tensor, hinge_angles: torch.Tensor) -> torch.Tensor:
        """Assemble a DoF vector from ball-joint quaternions and hinge angles.

        Args:
            joint_rot: ``[B, nbody, 4]`` local rotations (read for ball joints).
            hinge_angles: ``[B, nbody]`` angles (read for hinges).

        Returns:
            ``[B, ndof]`` joint coordinates.
        """
        parts = []
        for i, kind in enumerate(self.joint_kinds):
            if kind == "ball":
                parts.append(R.quat_to_exp_map(joint_rot[:, i]))
            elif kind == "hinge":
                parts.append(hinge_angles[:, i : i + 1])
        return torch.cat(parts, dim=-1) if parts else joint_rot.new_zeros(joint_rot.shape[0], 0)

    def forward_kinematics(
        self, root_pos: torch.Tensor, root_rot: torch.Tensor, dof_pos: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """World poses of every body frame.

        Args:
            root_pos: ``[B, 3]`` root link origin in the world.
            root_rot: ``[B, 4]`` root link rotation in the world.
            dof_pos: ``[B, ndof]`` joint coordinates.

        Returns:
            ``(body_pos [B, nbody, 3], body_rot [B, nbody, 4])`` link frame origins and
            rotations in the world.
        """
        return self.forward_kinematics_quats(root_pos, root_rot, self.joint_quats(dof_pos))

    def forward_kinematics_quats(
        self, root_pos: torch.Tensor, root_rot: torch.Tensor, joint_rot: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """World poses of every body frame from local joint rotations.

        Args:
            root_pos: ``[B, 3]`` root link origin in the world.
            root_rot: ``[B, 4]`` root link rotation in the world.
            joint_rot: ``[B, nbody, 4]`` local joint rotations (see :meth:`joint_quats`).

        Returns:
            ``(body_pos [B, nbody, 3], body_rot [B, nbody, 4])``. The loop runs over bodies,
            never over the batch.
        """
        dtype = root_pos.dtype
        local_pos = torch.as_tensor(self.local_pos, dtype=dtype, device=root_pos.device)
        local_rot = torch.as_tensor(self.local_rot, dtype=dtype, device=root_pos.device)
        identity = np.all(self.local_rot == np.array([1.0, 0.0, 0.0, 0.0]), axis=-1)
        pos: list[torch.Tensor] = [root_pos]
        rot: list[torch.Tensor] = [root_rot]
        for i in range(1, self.num_bodies):
            p = self.parents[i]
            pos.append(pos[p] + R.quat_rotate(rot[p], local_pos[i].expand_as(root_pos)))
            frame = rot[p] if identity[i] else R.quat_mul(rot[p], local_rot[i].expand_as(root_rot))
            rot.append(R.quat_mul(frame, joint_rot[:, i]))
        return torch.stack(pos, dim=1), torch.stack(rot, dim=1)

    def dof_velocity(self, dof0: torch.Tensor, dof1: torch.Tensor, dt: torch.Tensor) -> torch.Tensor:
        """Joint velocities from two poses by finite differences.

        Ball joints get the angular velocity in the child frame (MuJoCo's ``qvel``
        convention); hinges the angle difference.

        Args:
            dof0: ``[B, ndof]`` first pose.
            dof1: ``[B, ndof]`` second pose.
            dt: ``[B]`` time between them in seconds (> 0).

        Returns:
            ``[B, ndof]`` velocities.
        """
        vel = (dof1 - dof0) / dt[:, None]
        for kind, off in zip(self.joint_kinds, self.dof_offsets, strict=True):
            if kind == "ball":
                q0 = R.exp_map_to_quat(dof0[:, off : off + 3])
                q1 = R.exp_map_to_quat(dof1[:, off : off + 3])
                vel[:, off : off + 3] = R.quat_angular_velocity(q0, q1, dt, local=True)
        return vel


def skeleton_from_urdf(path: str | Path | URDFModel, root: str | None = None, scale: float = 1.0) -> Skeleton:
    """Build a :class:`Skeleton` from a URDF.

    Args:
        path: URDF file or an already parsed model.
        root: name of the root link; default: the tree's root. Links above it (e.g. a
            massless ``base`` fused by a fixed joint) are dropped.
        scale: multiplies every length (pybullet's ``globalScaling``).

    Raises:
        MotionDataError: unknown root link, or a joint type FK does not support.
    """
    model = path if isinstance(path, URDFModel) else load_urdf(path)
    if root is None:
        children = {j.child for j in model.joints}
        roots = [n for n in model.links if n not in children]
        root = roots[0]
    if root not in model.links:
        raise MotionDataError(f"{model.path}: root link {root!r} not found; links are {list(model.links)}")
    names, parents, jnames, kinds = [root], [-1], ["root"], ["free"]
    lpos, lrot, axes = [np.zeros(3)], [np.array([1.0, 0, 0, 0])], [np.array([1.0, 0, 0])]
    lower: list[float] = []
    upper: list[float] = []
    # Bodies follow the URDF's joint order (parents first), which is the DeepMimic layout.
    pending = [j for j in model.joints if j.parent != j.child]
    while True:
        ready = [j for j in pending if j.parent in names and j.child not in names]
        if not ready:
            break
        j = ready[0]
        pending.remove(j)
        kind = _JOINT_KIND.get(j.type)
        if kind is None:
            raise MotionDataError(f"{model.path}: joint {j.name!r} has type {j.type!r}, which FK does not support")
        names.append(j.child)
        parents.append(names.index(j.parent))
        jnames.append(j.name)
        kinds.append(kind)
        lpos.append(j.origin.xyz * scale)
        lrot.append(R.quat_from_rpy(j.origin.rpy))
        axes.append(j.axis)
        if kind == "ball":
            lower += [-np.inf] * 3
            upper += [np.inf] * 3
        elif kind == "hinge":
            lower.append(j.lower)
            upper.append(j.upper)
    return Skeleton(
        body_names=tuple(names),
        parents=tuple(parents),
        joint_names=tuple(jnames),
        joint_kinds=tuple(kinds),
        local_pos=np.stack(lpos),
        local_rot=np.stack(lrot),
        hinge_axis=np.stack(axes),
        dof_lower=np.array(lower),
        dof_upper=np.array(upper),
        urdf=model,
        scale=scale,
    )
