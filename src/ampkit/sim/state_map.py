"""The one joint map per character: skeleton layout <-> MuJoCo ``qpos`` / ``qvel`` / ``ctrl`` / bodies.

The skeleton (motion layer) stores a ball joint as an exponential map (3 numbers) and a
hinge as its angle, with bodies in URDF joint order. MuJoCo stores a ball joint as a
quaternion (4 numbers), numbers bodies depth first, and its free joint's ``qvel`` holds the
root's linear velocity in the world frame but its angular velocity in the root's own frame.
Ball-joint and hinge velocities have the same meaning on both sides (child-frame angular
velocity, angle rate), so they only move. Every method is vectorised over the batch: writers
take and return numpy float64 (MuJoCo's ``mjtNum``), readers return float64 torch tensors.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ampkit import rotations as R
from ampkit.errors import ConfigError
from ampkit.motion.skeleton import Skeleton


class StateMap:
    """Index maps between a :class:`Skeleton` and an ``MjModel`` built by :mod:`ampkit.characters.mjcf`."""

    def __init__(self, skeleton: Skeleton, model: Any) -> None:
        """Match bodies and joints by name.

        Raises:
            ConfigError: a skeleton body or joint is missing from the model, or has another kind.
        """
        import mujoco

        self.skeleton = skeleton
        self.nq, self.nv, self.nu = int(model.nq), int(model.nv), int(model.nu)
        obj = mujoco.mjtObj

        def ident(kind: Any, name: str) -> int:
            i = int(mujoco.mj_name2id(model, kind, name))
            if i < 0:
                raise ConfigError(f"MuJoCo model has no {kind.name} named {name!r} (build it with characters.mjcf)")
            return i

        #: ``[nbody]`` MuJoCo body id of each skeleton body.
        self.body_ids = np.array([ident(obj.mjOBJ_BODY, n) for n in skeleton.body_names])
        root = ident(obj.mjOBJ_JOINT, skeleton.joint_names[0])
        if int(model.jnt_type[root]) != int(mujoco.mjtJoint.mjJNT_FREE):
            raise ConfigError(f"joint {skeleton.joint_names[0]!r} must be a free joint")
        self.root_qadr, self.root_vadr = int(model.jnt_qposadr[root]), int(model.jnt_dofadr[root])
        ball_q, ball_v, ball_dof, ball_ctrl = [], [], [], []
        hinge_q, hinge_v, hinge_dof, hinge_ctrl = [], [], [], []
        for b, (jn, kind, off) in enumerate(
            zip(skeleton.joint_names, skeleton.joint_kinds, skeleton.dof_offsets, strict=True)
        ):
            if kind not in ("ball", "hinge"):
                continue
            j = ident(obj.mjOBJ_JOINT, jn)
            want = mujoco.mjtJoint.mjJNT_BALL if kind == "ball" else mujoco.mjtJoint.mjJNT_HINGE
            if int(model.jnt_type[j]) != int(want):
                raise ConfigError(
                    f"joint {jn!r} (body {skeleton.body_names[b]!r}) is a {kind} in the skeleton, not in MuJoCo"
                )
            ctrl = self._ctrl_indices(model, j, kind)
            if kind == "ball":
                ball_q.append(int(model.jnt_qposadr[j]))
                ball_v.append(int(model.jnt_dofadr[j]) + np.arange(3))
                ball_dof.append(off + np.arange(3))
                ball_ctrl.append(ctrl if len(ctrl) else np.full(3, -1))
            else:
                hinge_q.append(int(model.jnt_qposadr[j]))
                hinge_v.append(int(model.jnt_dofadr[j]))
                hinge_dof.append(off)
                hinge_ctrl.append(ctrl[0] if len(ctrl) else -1)
        #: ``[nball]`` qpos address of each ball joint's quaternion.
        self.ball_qadr = np.array(ball_q, dtype=np.int64)
        #: ``[nball, 3]`` skeleton DoF indices of each ball joint.
        self.ball_dof = np.array(ball_dof, dtype=np.int64).reshape(-1, 3)
        #: ``[nhinge]`` qpos address and ``[nhinge]`` skeleton DoF index of each hinge.
        self.hinge_qadr = np.array(hinge_q, dtype=np.int64)
        self.hinge_dof = np.array(hinge_dof, dtype=np.int64)
        #: ``[ndof]`` qvel index of each skeleton DoF.
        self.dof_vadr = np.zeros(skeleton.num_dof, dtype=np.int64)
        if len(ball_dof):
            self.dof_vadr[self.ball_dof.ravel()] = np.concatenate(ball_v)
        self.dof_vadr[self.hinge_dof] = np.array(hinge_v, dtype=np.int64)
        #: ``[ndof]`` ctrl index of each skeleton DoF (PD target), or -1 where a DoF has no servo.
        self.dof_ctrl = np.full(skeleton.num_dof, -1, dtype=np.int64)
        if len(ball_dof):
            self.dof_ctrl[self.ball_dof.ravel()] = np.concatenate(ball_ctrl)
        self.dof_ctrl[self.hinge_dof] = np.array(hinge_ctrl, dtype=np.int64)
        self._ball_qidx = (self.ball_qadr[:, None] + np.arange(4)).ravel()
        self._t_ball_qidx = torch.as_tensor(self._ball_qidx)
        self._t_ball_dof = torch.as_tensor(self.ball_dof.ravel())
        self._t_hinge_dof = torch.as_tensor(self.hinge_dof)
        self._t_hinge_qadr = torch.as_tensor(self.hinge_qadr)
        self._t_dof_vadr = torch.as_tensor(self.dof_vadr)

    @staticmethod
    def _ctrl_indices(model: Any, joint: int, kind: str) -> np.ndarray:
        """Controls of the actuators on ``joint``: 3 for a ball (one orientation or 3 position servos), 1 for a hinge.

        ``nu`` counts controls, not actuators (an orientation servo has 3): go through
        ``actuator_ctrladr`` / ``actuator_ctrlnum`` (MuJoCo 4; one control per actuator before).
        """
        nact = int(model.actuator_trnid.shape[0])
        ctrladr = np.asarray(getattr(model, "actuator_ctrladr", np.arange(nact)))
        ctrlnum = np.asarray(getattr(model, "actuator_ctrlnum", np.ones(nact, dtype=np.int64)))
        acts = [a for a in range(nact) if int(model.actuator_trnid[a, 0]) == joint]
        idx = [int(ctrladr[a]) + k for a in acts for k in range(int(ctrlnum[a]))]
        want = 3 if kind == "ball" else 1
        if idx and len(idx) != want:
            raise ConfigError(f"joint id {joint}: expected {want} PD controls, found {len(idx)}")
        return np.array(idx, dtype=np.int64)

    # ------------------------------------------------------------------ skeleton -> MuJoCo

    def qpos(self, root_pos: np.ndarray, root_rot: np.ndarray, dof_pos: np.ndarray) -> np.ndarray:
        """``[B, nq]`` MuJoCo positions from root ``[B, 3]``, ``[B, 4]`` and ``dof_pos [B, ndof]``."""
        b = root_pos.shape[0]
        q = np.zeros((b, self.nq))
        q[:, self.root_qadr : self.root_qadr + 3] = root_pos
        q[:, self.root_qadr + 3 : self.root_qadr + 7] = R.quat_normalize(root_rot)
        if len(self.ball_qadr):
            q[:, self._ball_qidx] = R.exp_map_to_quat(dof_pos[:, self.ball_dof]).reshape(b, -1)
        q[:, self.hinge_qadr] = dof_pos[:, self.hinge_dof]
        return q

    def qvel(
        self, root_rot: np.ndarray, root_lin_vel: np.ndarray, root_ang_vel: np.ndarray, dof_vel: np.ndarray
    ) -> np.ndarray:
        """``[B, nv]`` MuJoCo velocities; ``root_ang_vel [B, 3]`` is world frame, stored in the root frame."""
        v = np.zeros((root_rot.shape[0], self.nv))
        v[:, self.root_vadr : self.root_vadr + 3] = root_lin_vel
        v[:, self.root_vadr + 3 : self.root_vadr + 6] = R.quat_rotate_inverse(R.quat_normalize(root_rot), root_ang_vel)
        v[:, self.dof_vadr] = dof_vel
        return v

    def ctrl(self, targets: np.ndarray) -> np.ndarray:
        """``[B, nu]`` MuJoCo controls from PD targets ``[B, ndof]`` in the skeleton's DoF layout."""
        c = np.zeros((targets.shape[0], self.nu))
        has = self.dof_ctrl >= 0
        c[:, self.dof_ctrl[has]] = targets[:, has]
        return c

    # ------------------------------------------------------------------ MuJoCo -> skeleton (torch)

    def root_and_dofs(self, qpos: np.ndarray | torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(root_pos [B, 3], root_rot [B, 4] unit, dof_pos [B, ndof])`` from ``qpos [B, nq]`` (float64 tensors)."""
        q = torch.as_tensor(qpos, dtype=torch.float64)
        b = q.shape[0]
        dof = q.new_zeros(b, self.skeleton.num_dof)
        if len(self.ball_qadr):
            dof[:, self._t_ball_dof] = R.quat_to_exp_map(q[:, self._t_ball_qidx].reshape(b, -1, 4)).reshape(b, -1)
        dof[:, self._t_hinge_dof] = q[:, self._t_hinge_qadr]
        a = self.root_qadr
        return q[:, a : a + 3].clone(), R.quat_normalize(q[:, a + 3 : a + 7]), dof

    def velocities(
        self, root_rot: torch.Tensor, qvel: np.ndarray | torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(root_lin_vel [B, 3], root_ang_vel [B, 3] world, dof_vel [B, ndof])`` from ``qvel [B, nv]``."""
        v = torch.as_tensor(qvel, dtype=torch.float64)
        a = self.root_vadr
        ang = R.quat_rotate(torch.as_tensor(root_rot, dtype=torch.float64), v[:, a + 3 : a + 6])
        return v[:, a : a + 3].clone(), ang, v[:, self._t_dof_vadr]
