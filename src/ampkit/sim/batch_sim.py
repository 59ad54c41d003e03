"""N copies of one character, stepped together in C, one call per control period.

All environments live in one ``mujoco.batch.Batch``: a control step writes the PD targets of
every environment into the bound ``ctrl`` rows and calls ``Batch.step(nstep=substeps)``,
which runs every ``mj_step`` in C on a thread pool with the GIL released. Results are
bit-identical at any thread count. ``stage=mjSTAGE_POS`` makes ``xpos``/``xquat`` describe
the state after the step (without it they lag one substep). There is no Python loop over
environments anywhere: states, targets and contacts move as ``[N, ...]`` arrays.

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

        Raises:
            ConfigError: a bad value; the message names it.
        """
        import mujoco
        import mujoco.batch

        self.spec = get_character(character) if isinstance(character, str) else character
        if num_envs < 1:
            raise ConfigError(f"BatchSim num_envs must be >= 1, got {num_envs}")
        if not (control_hz > 0 and sim_hz > 0):
            raise ConfigError(f"BatchSim control_hz and sim_hz must be > 0, got {control_hz}, {sim_hz}")
        ratio = sim_hz / control_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(f"BatchSim sim_hz ({sim_hz}) must be a whole multiple of control_hz ({control_hz})")
        if threads < 0:
            raise ConfigError(f"BatchSim threads must be >= 0 (0: all cores), got {threads}")
        if not max_speed > 0:
            raise ConfigError(f"BatchSim max_speed must be > 0, got {max_speed}")
        self.num_envs = int(num_envs)
        self.control_hz, self.sim_hz = float(control_hz), float(sim_hz)
        self.substeps = int(round(ratio))
        self.threads = int(threads) or (os.cpu_count() or 1)
        self.max_speed = float(max_speed)
        self.dtype = dtype
        cfg = mjcf or MJCFConfig()
        self.mjcf = MJCFConfig(**{**cfg.__dict__, "timestep": 1.0 / self.sim_hz})
        self.skeleton = self.spec.skeleton()
        self.model: Any = load_model(self.spec, self.mjcf)
        self.map = StateMap(self.skeleton, self.model)
        self.batch = mujoco.batch.Batch(self.model, self.num_envs, self.threads)
        self._stage_pos = int(mujoco.mjtStage.mjSTAGE_POS)
        # MuJoCo resets a simulation itself on a bad qpos/qvel/qacc/ctrl and counts a warning.
        w = mujoco.mjtWarning
        self._bad_warnings = [int(x) for x in (w.mjWARN_BADQPOS, w.mjWARN_BADQVEL, w.mjWARN_BADQACC, w.mjWARN_BADCTRL)]
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._warm = self.batch.bind("qacc_warmstart")
        self._xpos = self.batch.bind("xpos")
        self._xquat = self.batch.bind("xquat")
        self._sensor = self.batch.bind("sensordata") if self.mjcf.contact_sensors else None
        foot = np.zeros(self.skeleton.num_bodies, dtype=bool)
        for name in self.spec.foot_bodies:
            foot[self.skeleton.body_index(name)] = True
        self._non_foot = torch.as_tensor(~foot)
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
        if ids is None:
            return np.arange(self.num_envs)
        out = np.asarray(ids.cpu() if isinstance(ids, torch.Tensor) else ids)
        if out.dtype == bool:
            out = np.flatnonzero(out)
        out = out.astype(np.int64).ravel()
        if out.size and (out.min() < 0 or out.max() >= self.num_envs):
            raise ConfigError(f"env ids must lie in [0, {self.num_envs}), got {out.min()}..{out.max()}")
        if np.unique(out).size != out.size:
            raise ConfigError(f"env ids must be distinct, got {out.tolist()}")
        return out

    def reset(self, ids: Ids = None) -> None:
        """Put environments in the standing pose at rest, PD targets holding it."""
        idx = np.sort(self._ids(ids))
        if idx.size == 0:
            return
        self.batch.reset(idx)
        self._ctrl[idx] = self.map.ctrl(self.map.root_and_dofs(self._qpos[idx])[2].numpy())
        self.batch.forward(idx, stage=self._stage_pos)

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
        self.batch.forward(np.sort(idx), stage=self._stage_pos)

    def set_root_state(self, state: BodyState, ids: Ids = None) -> None:
        """Overwrite only the root's pose and velocity (joints keep theirs); body poses update at the next step."""
        idx = self._ids(ids)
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

    def body_contact(self, ids: Ids = None) -> torch.Tensor:
        """``[n, nbody]`` bool: body in contact with the floor at the current state (one contact sensor per body)."""
        idx = self._ids(ids)
        if self._sensor is None:
            raise ConfigError("body_contact needs MJCFConfig(contact_sensors=True)")
        return torch.as_tensor(self._sensor[idx] > 0)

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
        failed = bad_input.copy()
        try:
            self.batch.step(nstep=nstep, stage=self._stage_pos)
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
        )
