"""N copies of one character, stepped together in C, one call per control period.

All environments live in one ``mujoco.batch.Batch``: a control step writes the PD targets of
every environment into the bound ``ctrl`` rows and calls ``Batch.step(nstep=substeps)``,
which runs every ``mj_step`` in C on a thread pool with the GIL released. Results are
bit-identical at any thread count. ``stage=mjSTAGE_POS`` makes ``xpos``/``xquat`` describe
the state after the step (without it they lag one substep). There is no Python loop over
environments anywhere: states, targets and contacts move as ``[N, ...]`` arrays.

With ``readouts=True`` the simulator also reports, per control step, the physics that safety
rewards need (:class:`SimReadouts`): the PD servo torques and the feet's floor contact forces
of the last substep, and the feet's heights and horizontal speeds after the step. They cost
one extra velocity stage per control step, a force sensor per foot evaluated at every substep,
and four more bound arrays, so they are off by default.

Environments that blow up (MuJoCo's own error or bad-acceleration warning, a non-finite or
huge velocity) are reset to the standing pose and reported in :attr:`SimStep.failed`, so that
the caller can re-initialise them; the others are untouched.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ampkit.characters import CharacterSpec, get_character
from ampkit.characters.mjcf import MJCFConfig, load_model
from ampkit.errors import ConfigError
from ampkit.sim.state_map import StateMap
from ampkit.state import BodyState

Ids = torch.Tensor | np.ndarray | list[int] | None


@dataclass
class SimReadouts:
    """Physics read-outs of every environment, batch first (``BatchSim(readouts=True)``).

    After :meth:`BatchSim.step`, torques and contact forces are those of the step's last
    substep (as MuJoCo computed them before integrating it), heights and speeds describe the
    state after the step. After :meth:`BatchSim.set_state` / :meth:`BatchSim.reset` all of them
    describe the state just set, with the holding PD targets (a forward pass there).
    """

    joint_torque: torch.Tensor
    """``[N, ndof]`` PD servo torque on each DoF in the skeleton layout (MuJoCo's ``qfrc_actuator``, so
    clamped to the torque limit: a ball joint's norm under the default orientation servo, each of its
    axes under ``position3``; ball joints: child-frame axes; 0 where a DoF has no servo), N m."""
    foot_force: torch.Tensor
    """``[N, F, 3]`` world-frame force of the floor on each ``spec.foot_bodies`` entry (N)."""
    foot_height: torch.Tensor
    """``[N, F]`` height of each foot's collision-shape centre above the floor (m): at rest on a flat
    foot, its half height."""
    foot_speed: torch.Tensor
    """``[N, F]`` horizontal speed of each foot's collision-shape centre (m/s)."""

    @property
    def foot_normal_force(self) -> torch.Tensor:
        """``[N, F]`` the vertical (floor-normal) part of :attr:`foot_force`."""
        return self.foot_force[..., 2]

    @property
    def foot_force_magnitude(self) -> torch.Tensor:
        """``[N, F]`` the magnitude of :attr:`foot_force`."""
        return self.foot_force.norm(dim=-1)


@dataclass
class SimStep:
    """What one control step returns, batch first."""

    state: BodyState
    """The state of every environment after the step (failed ones: after their reset)."""
    body_contact: torch.Tensor
    """``[N, nbody]`` bool: body touches the floor (skeleton body order)."""
    fallen: torch.Tensor
    """``[N]`` bool: a body other than ``spec.foot_bodies`` touches the floor (early termination)."""
    failed: torch.Tensor
    """``[N]`` bool: the simulation blew up during the step and was reset to the standing pose."""
    readouts: SimReadouts | None = None
    """Torques, foot forces, heights and speeds; only with ``BatchSim(readouts=True)``."""


def check_rates(who: str, num_envs: int, control_hz: float, sim_hz: float, max_speed: float) -> int:
    """Physics substeps per control step; ConfigError (naming ``who`` and the value) for a bad size or rate."""
    if num_envs < 1:
        raise ConfigError(f"{who} num_envs must be >= 1, got {num_envs}")
    if not (control_hz > 0 and sim_hz > 0):
        raise ConfigError(f"{who} control_hz and sim_hz must be > 0, got {control_hz}, {sim_hz}")
    ratio = sim_hz / control_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ConfigError(f"{who} sim_hz ({sim_hz}) must be a whole multiple of control_hz ({control_hz})")
    if not max_speed > 0:
        raise ConfigError(f"{who} max_speed must be > 0, got {max_speed}")
    return int(round(ratio))


def env_ids(ids: Ids, num_envs: int) -> np.ndarray:
    """Environment indices ``[n]`` int64 of ``ids`` (None: all; a bool mask; indices), checked in range and distinct."""
    if ids is None:
        return np.arange(num_envs)
    out = np.asarray(ids.cpu() if isinstance(ids, torch.Tensor) else ids)
    if out.dtype == bool:
        out = np.flatnonzero(out)
    out = out.astype(np.int64).ravel()
    if out.size and (out.min() < 0 or out.max() >= num_envs):
        raise ConfigError(f"env ids must lie in [0, {num_envs}), got {out.min()}..{out.max()}")
    if np.unique(out).size != out.size:
        raise ConfigError(f"env ids must be distinct, got {out.tolist()}")
    return out


def non_foot_mask(spec: CharacterSpec) -> torch.Tensor:
    """``[nbody]`` bool: the bodies of ``spec``'s skeleton that are not feet (their floor contact is a fall)."""
    skeleton = spec.skeleton()
    foot = np.zeros(skeleton.num_bodies, dtype=bool)
    for name in spec.foot_bodies:
        foot[skeleton.body_index(name)] = True
    return torch.as_tensor(~foot)


class BatchSim:
    """``num_envs`` simulations of one character with PD targets as actions."""

    def __init__(
        self,
        character: str | CharacterSpec,
        num_envs: int,
        control_hz: float = 30.0,
        sim_hz: float = 600.0,
        threads: int = 0,
        mjcf: MJCFConfig | None = None,
        max_speed: float = 1000.0,
        dtype: torch.dtype = torch.float32,
        readouts: bool = False,
    ) -> None:
        """Build the model and the batch.

        Args:
            character: character name or spec.
            num_envs: number of environments ``N``.
            control_hz: PD targets change at this rate.
            sim_hz: physics rate; must be a whole multiple of ``control_hz``.
            threads: stepping threads; 0: all CPU cores.
            mjcf: model options (its ``timestep`` is replaced by ``1 / sim_hz``).
            max_speed: a joint or root speed above this (rad/s or m/s) counts as a blow-up.
            dtype: floating point type of the returned tensors.
            readouts: also compute :class:`SimReadouts` (torques, foot forces, heights, speeds).

        Raises:
            ConfigError: a bad value; the message names it.
        """
        import mujoco
        import mujoco.batch

        self.spec = get_character(character) if isinstance(character, str) else character
        self.substeps = check_rates("BatchSim", num_envs, control_hz, sim_hz, max_speed)
        if threads < 0:
            raise ConfigError(f"BatchSim threads must be >= 0 (0: all cores), got {threads}")
        self.num_envs = int(num_envs)
        self.control_hz, self.sim_hz = float(control_hz), float(sim_hz)
        self.threads = int(threads) or (os.cpu_count() or 1)
        self.max_speed = float(max_speed)
        self.dtype = dtype
        cfg = mjcf or MJCFConfig()
        extra = {"foot_force_sensors": True} if readouts else {}
        self.mjcf = MJCFConfig(**{**cfg.__dict__, "timestep": 1.0 / self.sim_hz, **extra})
        self.skeleton = self.spec.skeleton()
        self.model: Any = load_model(self.spec, self.mjcf)
        self.map = StateMap(self.skeleton, self.model)
        self.batch = mujoco.batch.Batch(self.model, self.num_envs, self.threads)
        self._stage_pos = int(mujoco.mjtStage.mjSTAGE_POS)
        self.has_readouts = bool(readouts)
        # With read-outs: the velocity stage after a step (foot speeds), mj_forward after a set.
        self._stage_step = int(mujoco.mjtStage.mjSTAGE_VEL) if readouts else self._stage_pos
        self._stage_set = int(mujoco.mjtStage.mjSTAGE_ACC) if readouts else self._stage_pos
        # MuJoCo resets a simulation itself on a bad qpos/qvel/qacc/ctrl and counts a warning.
        w = mujoco.mjtWarning
        self._bad_warnings = [int(x) for x in (w.mjWARN_BADQPOS, w.mjWARN_BADQVEL, w.mjWARN_BADQACC, w.mjWARN_BADCTRL)]
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._warm = self.batch.bind("qacc_warmstart")
        self._time = self.batch.bind("time")
        self._xpos = self.batch.bind("xpos")
        self._xquat = self.batch.bind("xquat")
        self._subtree_com = self.batch.bind("subtree_com")
        self._sensordata: np.ndarray | None = self.batch.bind("sensordata") if self.model.nsensor else None
        self._sensor = (
            self._sensordata[:, : self.skeleton.num_bodies]
            if self._sensordata is not None and self.mjcf.contact_sensors
            else None
        )
        if readouts:
            self._init_readouts()
        self._non_foot = non_foot_mask(self.spec)
        self.default_qpos = np.asarray(self.model.qpos0, dtype=np.float64).copy()
        self.reset()

    # ------------------------------------------------------------------ properties

    @property
    def num_dof(self) -> int:
        """Length of a PD target vector (skeleton DoF layout)."""
        return self.skeleton.num_dof

    @property
    def control_dt(self) -> float:
        """Seconds per control step."""
        return 1.0 / self.control_hz

    # ------------------------------------------------------------------ state get/set

    def _ids(self, ids: Ids) -> np.ndarray:
        return env_ids(ids, self.num_envs)

    def reset(self, ids: Ids = None) -> None:
        """Put environments in the standing pose at rest, PD targets holding it."""
        idx = np.sort(self._ids(ids))
        if idx.size == 0:
            return
        self.batch.reset(idx)
        self._ctrl[idx] = self.map.ctrl(self.map.root_and_dofs(self._qpos[idx])[2].numpy())
        self.batch.forward(idx, stage=self._stage_set)

    def set_state(self, state: BodyState, ids: Ids = None) -> None:
        """Set environments ``ids`` (default all) to ``state`` (batch ``len(ids)``), PD targets holding its pose.

        Only roots and DoF are read; body poses follow by forward kinematics.
        """
        idx = self._ids(ids)
        if state.batch_size != idx.size:
            raise ConfigError(f"set_state: state has batch {state.batch_size}, but {idx.size} env ids were given")
        if idx.size == 0:
            return
        s = {k: v.detach().cpu().double().numpy() for k, v in state.as_dict().items()}
        self._qpos[idx] = self.map.qpos(s["root_pos"], s["root_rot"], s["dof_pos"])
        self._qvel[idx] = self.map.qvel(s["root_rot"], s["root_lin_vel"], s["root_ang_vel"], s["dof_vel"])
        self._warm[idx] = 0.0
        self._ctrl[idx] = self.map.ctrl(s["dof_pos"])
        self.batch.forward(np.sort(idx), stage=self._stage_set)

    def state_dict(self) -> dict[str, torch.Tensor]:
        """MuJoCo's state of every environment (``qpos``, ``qvel``, ``ctrl``, the warm start and the time).

        With it a simulator of the same model and size continues bit for bit (exact resume).
        """
        return {k: torch.from_numpy(np.array(v)) for k, v in
                (("qpos", self._qpos), ("qvel", self._qvel), ("ctrl", self._ctrl), ("warm", self._warm),
                 ("time", self._time))}  # fmt: skip

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`state_dict` output; positions, contacts, sensors and (``readouts``) forces are recomputed.

        With ``readouts`` the forward pass runs to the acceleration stage as :meth:`set_state` does: at the
        position stage alone the foot forces, foot speeds and servo torques held another environment's
        values in a non-persistent batch until the next step (until 2026-12-25).
        """
        if tuple(state["qpos"].shape) != tuple(np.shape(self._qpos)):
            raise ConfigError(
                f"simulator state has qpos of shape {tuple(state['qpos'].shape)}, this simulator "
                f"{tuple(np.shape(self._qpos))} (another model or number of environments)"
            )
        for k, v in (("qpos", self._qpos), ("qvel", self._qvel), ("ctrl", self._ctrl), ("warm", self._warm),
                     ("time", self._time)):  # fmt: skip
            v[:] = state[k].numpy()
        self.batch.forward(np.arange(self.num_envs), stage=self._stage_set)

    def set_root_state(self, state: BodyState, ids: Ids = None) -> None:
        """Overwrite only the root's pose and velocity (joints keep theirs); body poses update at the next step."""
        idx = self._ids(ids)
        if state.batch_size != idx.size:
            raise ConfigError(f"set_root_state: state has batch {state.batch_size}, but {idx.size} env ids were given")
        s = {
            k: getattr(state, k).detach().cpu().double().numpy()
            for k in ("root_pos", "root_rot", "root_lin_vel", "root_ang_vel")
        }
        qa, va = self.map.root_qadr, self.map.root_vadr
        q = self._qpos[idx]
        v = self._qvel[idx]
        q[:, qa : qa + 3] = s["root_pos"]
        q[:, qa + 3 : qa + 7] = s["root_rot"] / np.linalg.norm(s["root_rot"], axis=-1, keepdims=True)
        full = self.map.qvel(s["root_rot"], s["root_lin_vel"], s["root_ang_vel"], np.zeros((idx.size, self.num_dof)))
        v[:, va : va + 6] = full[:, va : va + 6]
        self._qpos[idx] = q
        self._qvel[idx] = v

    def get_state(self, ids: Ids = None) -> BodyState:
        """The :class:`BodyState` of environments ``ids`` (default all) as of the last step or set."""
        rows = slice(None) if ids is None else self._ids(ids)
        body = self.map.body_ids
        root_pos, root_rot, dof_pos = self.map.root_and_dofs(torch.from_numpy(self._qpos[rows]))
        lin, ang, dof_vel = self.map.velocities(root_rot, torch.from_numpy(self._qvel[rows]))
        # Fancy indexing copies out of MuJoCo's (read-only, live) arrays.
        body_pos = torch.from_numpy(self._xpos[rows][:, body])
        body_rot = torch.from_numpy(self._xquat[rows][:, body])
        out = (root_pos, root_rot, lin, ang, dof_pos, dof_vel, body_pos, body_rot)
        return BodyState(*(x.to(self.dtype) for x in out))

    def qpos(self, ids: Ids = None) -> np.ndarray:
        """``[n, nq]`` copy of MuJoCo's ``qpos`` of environments ``ids`` (default all), as of the last step or set.

        Read-only: writing to the returned array does not touch the simulation (use :meth:`set_state`).
        With :meth:`qvel` and :meth:`ctrl` it lets a plain ``mujoco.MjData`` of :attr:`model` start where
        an environment is (e.g. to time single-thread ``mj_step`` on the states the batch simulates).
        """
        return np.array(self._qpos[self._ids(ids)], dtype=np.float64)

    def qvel(self, ids: Ids = None) -> np.ndarray:
        """``[n, nv]`` copy of MuJoCo's ``qvel`` of environments ``ids`` (default all); read-only like :meth:`qpos`."""
        return np.array(self._qvel[self._ids(ids)], dtype=np.float64)

    def ctrl(self, ids: Ids = None) -> np.ndarray:
        """``[n, nu]`` copy of the MuJoCo controls (PD targets) of environments ``ids`` (default all).

        After :meth:`set_state` / :meth:`reset` they hold the pose just set; after :meth:`step`, the
        step's targets. Read-only like :meth:`qpos`.
        """
        return np.array(self._ctrl[self._ids(ids)], dtype=np.float64)

    def com(self) -> torch.Tensor:
        """``[N, 3]`` whole-body centre of mass of every environment (MuJoCo's subtree COM of the root body)."""
        return torch.from_numpy(np.array(self._subtree_com[:, self.map.body_ids[0]])).to(self.dtype)

    def body_contact(self, ids: Ids = None) -> torch.Tensor:
        """``[n, nbody]`` bool: body in contact with the floor at the current state (one contact sensor per body)."""
        idx = self._ids(ids)
        if self._sensor is None:
            raise ConfigError("body_contact needs MJCFConfig(contact_sensors=True)")
        return torch.as_tensor(self._sensor[idx] > 0)

    # ------------------------------------------------------------------ read-outs

    def _init_readouts(self) -> None:
        """Bind the arrays and build the index maps that :meth:`readouts` gathers from."""
        import mujoco

        m = self.model
        feet = [self.skeleton.body_index(n) for n in self.spec.foot_bodies]
        foot_bodies = self.map.body_ids[feet]
        geoms = []
        for name, b in zip(self.spec.foot_bodies, foot_bodies, strict=True):
            own = np.flatnonzero(np.asarray(m.geom_bodyid) == b)
            if own.size == 0:
                raise ConfigError(f"foot body {name!r} of {self.spec.name!r} has no collision shape to read")
            geoms.append(int(own[0]))
        self._foot_geoms = np.array(geoms, dtype=np.int64)
        self._foot_bodies = np.asarray(foot_bodies, dtype=np.int64)
        self._foot_roots = np.asarray(m.body_rootid)[self._foot_bodies]
        sens = mujoco.mjtObj.mjOBJ_SENSOR
        adr = [int(m.sensor_adr[mujoco.mj_name2id(m, sens, f"foot_force_{n}")]) for n in self.spec.foot_bodies]
        self._foot_force_cols = (np.array(adr, dtype=np.int64)[:, None] + np.arange(3)).ravel()
        self._qfrc_act = self.batch.bind("qfrc_actuator")
        self._geom_xpos = self.batch.bind("geom_xpos")
        self._cvel = self.batch.bind("cvel")

    def readouts(self, ids: Ids = None) -> SimReadouts:
        """:class:`SimReadouts` of environments ``ids`` (default all); needs ``BatchSim(readouts=True)``.

        Gathered from MuJoCo's arrays with fancy indexing, no loop over environments. The foot
        speed is the linear velocity of the shape centre ``p``: ``v + w x (p - c)`` from the
        body's spatial velocity ``(w, v)`` about its tree's centre of mass ``c`` (``cvel``).
        """
        if not self.has_readouts or self._sensordata is None:
            raise ConfigError("readouts need BatchSim(..., readouts=True)")
        rows = slice(None) if ids is None else self._ids(ids)
        n_feet = self._foot_geoms.size
        torque = self._qfrc_act[rows][:, self.map.dof_vadr]
        # The sensor reports the force of the foot on the floor; the floor pushes back.
        force = -self._sensordata[rows][:, self._foot_force_cols].reshape(-1, n_feet, 3)
        pos = self._geom_xpos[rows][:, self._foot_geoms]  # [n, F, 3]
        cvel = self._cvel[rows][:, self._foot_bodies]  # [n, F, 6] (angular, linear)
        lever = pos - self._subtree_com[rows][:, self._foot_roots]
        vel = cvel[..., 3:] + np.cross(cvel[..., :3], lever)
        out = (torque, force, pos[..., 2], np.linalg.norm(vel[..., :2], axis=-1))
        return SimReadouts(*(torch.from_numpy(np.ascontiguousarray(x)).to(self.dtype) for x in out))

    # ------------------------------------------------------------------ stepping

    def step(self, targets: torch.Tensor | np.ndarray, substeps: int | None = None) -> SimStep:
        """Advance every environment by one control period under PD targets.

        Args:
            targets: ``[N, ndof]`` joint targets in the skeleton's DoF layout (exp map per
                ball joint, angle per hinge).
            substeps: physics steps to take (default ``sim_hz / control_hz``).

        Returns:
            The :class:`SimStep` after the step.
        """
        import mujoco.batch

        nstep = self.substeps if substeps is None else int(substeps)
        if nstep < 1:
            raise ConfigError(f"step: substeps must be >= 1, got {substeps}")
        tgt = (
            targets.detach().cpu().double().numpy()
            if isinstance(targets, torch.Tensor)
            else np.asarray(targets, np.float64)
        )
        if tgt.shape != (self.num_envs, self.num_dof):
            raise ConfigError(f"step: targets must be [{self.num_envs}, {self.num_dof}], got {list(tgt.shape)}")
        bad_input = ~np.isfinite(tgt).all(axis=1)
        tgt = np.where(np.isfinite(tgt), tgt, 0.0)
        self._ctrl[:] = self.map.ctrl(tgt)
        warn0 = self.batch.warning[:, self._bad_warnings, 1].sum(axis=1)
        failed = np.array(bad_input, dtype=bool)
        try:
            self.batch.step(nstep=nstep, stage=self._stage_step)
        except mujoco.batch.SimulationError as e:
            failed[np.asarray(e.ids, dtype=np.int64)] = True
        warn1 = self.batch.warning[:, self._bad_warnings, 1].sum(axis=1)
        failed |= warn1 > warn0
        failed |= ~np.isfinite(self._qpos).all(axis=1) | ~np.isfinite(self._qvel).all(axis=1)
        failed |= np.abs(self._qvel).max(axis=1) > self.max_speed
        if failed.any():
            self.reset(np.flatnonzero(failed))
        contact = (
            self.body_contact()
            if self._sensor is not None
            else torch.zeros(self.num_envs, self.skeleton.num_bodies, dtype=torch.bool)
        )
        return SimStep(
            state=self.get_state(),
            body_contact=contact,
            fallen=(contact & self._non_foot).any(dim=1),
            failed=torch.as_tensor(failed),
            readouts=self.readouts() if self.has_readouts else None,
        )
