"""N copies of one character on MuJoCo Warp: the GPU physics backend behind the BatchSim interface.

:class:`WarpSim` takes and returns what :class:`~ampkit.sim.batch_sim.BatchSim` does (PD targets in the
skeleton's DoF layout, :class:`~ampkit.state.BodyState`, floor contacts per body, a :class:`SimStep`), so
code written against BatchSim runs on either. The simulation lives in one ``mujoco_warp.Data`` with one
world per environment; its arrays are read and written through torch views of Warp's memory
(``warp.to_torch``, no copies), and every tensor returned lies on the Warp device (``cuda:N``, or ``cpu``:
Warp's CPU device, slow, for development and tests on machines without a GPU) unless ``out_device`` says
otherwise.

What differs from BatchSim:

- MuJoCo Warp has no ``orientation`` actuator, so ball joints are driven by ``position3`` servos
  (3 exp-map components; :class:`~ampkit.characters.mjcf.MJCFConfig`), which is the default here;
- single precision (MuJoCo Warp's float32), so states agree with the CPU backend to about 1e-6 after
  a step, not bit for bit;
- no per-environment models (domain randomisation) and no safety read-outs;
- a blow-up is a non-finite or too fast state (MuJoCo Warp reports no warnings); such environments are
  reset to the standing pose and reported in :attr:`SimStep.failed`.

On CUDA the substeps of a control step are recorded once as a CUDA graph and replayed (``graph=True``).
Needs the ``warp`` extra: ``pip install 'ampkit[warp]'`` (mujoco-warp and warp-lang).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ampkit.characters import CharacterSpec, get_character
from ampkit.characters.mjcf import MJCFConfig, load_model
from ampkit.errors import ConfigError
from ampkit.sim.batch_sim import Ids, SimStep, check_rates, env_ids, non_foot_mask
from ampkit.sim.state_map import StateMap
from ampkit.state import BodyState


def import_warp() -> tuple[Any, Any]:
    """``(warp, mujoco_warp)``; ConfigError saying how to install them where they are missing."""
    try:
        import mujoco_warp
        import warp
    except ImportError as e:
        raise ConfigError(
            f"the MuJoCo Warp backend needs mujoco-warp and warp-lang ({e}); install them with "
            "pip install 'ampkit[warp]' (or choose the CPU backend, BatchSim)"
        ) from e
    warp.config.log_level = warp.LOG_WARNING  # no line per kernel module loaded (dozens each run)
    return warp, mujoco_warp


class WarpSim:
    """``num_envs`` simulations of one character on MuJoCo Warp, PD targets as actions."""

    def __init__(
        self,
        character: str | CharacterSpec,
        num_envs: int,
        control_hz: float = 30.0,
        sim_hz: float = 600.0,
        device: str = "cuda",
        mjcf: MJCFConfig | None = None,
        max_speed: float = 1000.0,
        dtype: torch.dtype = torch.float32,
        graph: bool = True,
        out_device: str | None = None,
    ) -> None:
        """Build the model on the Warp device and one world per environment.

        Args:
            character: character name or spec.
            num_envs: number of environments (Warp worlds) ``N``.
            control_hz: PD targets change at this rate.
            sim_hz: physics rate; a whole multiple of ``control_hz``.
            device: Warp device: ``cuda``, ``cuda:N`` or ``cpu``.
            mjcf: model options (default: ``position3`` ball servos; its ``timestep`` becomes ``1 / sim_hz``).
            max_speed: a joint or root speed above this (rad/s or m/s) counts as a blow-up.
            dtype: floating point type of the returned tensors.
            graph: on CUDA, replay a control step's substeps as one recorded CUDA graph.
            out_device: where returned tensors go (states, contacts, the failed mask, the COM); None: the
                Warp device (no copies). A CPU environment fed by GPU physics passes ``"cpu"``.

        Raises:
            ConfigError: a bad value, an ``orientation`` ball servo, an unknown device or missing packages.
        """
        wp, mjw = import_warp()
        self.spec = get_character(character) if isinstance(character, str) else character
        self.substeps = check_rates("WarpSim", num_envs, control_hz, sim_hz, max_speed)
        cfg = mjcf or MJCFConfig(ball_actuator="position3")
        if cfg.ball_actuator != "position3":
            raise ConfigError(
                f"WarpSim mjcf.ball_actuator={cfg.ball_actuator!r}: MuJoCo Warp has no orientation actuator; "
                "use MJCFConfig(ball_actuator='position3')"
            )
        try:
            self.wp_device = wp.get_device(device)
        except (RuntimeError, ValueError) as e:
            raise ConfigError(f"WarpSim device={device!r}: {e} (Warp sees {wp.get_devices()})") from e
        self.num_envs = int(num_envs)
        self.control_hz, self.sim_hz = float(control_hz), float(sim_hz)
        self.max_speed, self.dtype = float(max_speed), dtype
        self.mjcf = MJCFConfig(**{**cfg.__dict__, "timestep": 1.0 / self.sim_hz, "foot_force_sensors": False})
        self.skeleton = self.spec.skeleton()
        self.model: Any = load_model(self.spec, self.mjcf)
        self.map = StateMap(self.skeleton, self.model)
        self._wp, self._mjw = wp, mjw
        with wp.ScopedDevice(self.wp_device):
            self.m = mjw.put_model(self.model)
            self.d = mjw.make_data(self.model, nworld=self.num_envs)
        self.device = torch.device(wp.device_to_torch(self.wp_device))
        self.out_device = torch.device(out_device) if out_device is not None else self.device
        view = wp.to_torch
        self._qpos, self._qvel, self._ctrl = view(self.d.qpos), view(self.d.qvel), view(self.d.ctrl)
        self._warm, self._time = view(self.d.qacc_warmstart), view(self.d.time)
        self._xpos, self._xquat, self._subtree_com = view(self.d.xpos), view(self.d.xquat), view(self.d.subtree_com)
        nb = self.skeleton.num_bodies
        self._sensor = view(self.d.sensordata)[:, :nb] if self.model.nsensor and self.mjcf.contact_sensors else None
        self._body = torch.as_tensor(self.map.body_ids, device=self.device)
        self._non_foot = non_foot_mask(self.spec).to(self.out_device)
        cols = torch.as_tensor(self.map.dof_ctrl, device=self.device)
        self._dof_has_ctrl = cols >= 0  # [ndof]: DoFs with an actuator, and their ctrl columns
        self._ctrl_cols = cols[self._dof_has_ctrl]
        self._qpos0 = torch.as_tensor(np.asarray(self.model.qpos0), dtype=self._qpos.dtype, device=self.device)
        self._graph: Any = None
        self._use_graph = bool(graph) and self.wp_device.is_cuda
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

    def _ids(self, ids: Ids) -> torch.Tensor:
        return torch.as_tensor(env_ids(ids, self.num_envs), device=self.device)

    def _put(self, dst: torch.Tensor, idx: torch.Tensor, rows: np.ndarray) -> None:
        """Write float64 numpy ``rows`` into Warp's array ``dst`` at environments ``idx`` (in place)."""
        dst[idx] = torch.as_tensor(rows, dtype=dst.dtype).to(self.device)

    def _forward(self) -> None:
        """Positions, contacts and sensors of the current states (every world; their states are unchanged)."""
        with self._wp.ScopedDevice(self.wp_device):
            self._mjw.forward(self.m, self.d)

    def reset(self, ids: Ids = None) -> None:
        """Put environments in the standing pose at rest, PD targets holding it."""
        idx = self._ids(ids)
        if idx.numel() == 0:
            return
        self._qpos[idx] = self._qpos0
        for arr in (self._qvel, self._warm):
            arr[idx] = 0.0
        self._time[idx] = 0.0
        dofs = self.map.root_and_dofs(self._qpos[idx].cpu())[2].numpy()
        self._put(self._ctrl, idx, self.map.ctrl(dofs))
        self._forward()

    def set_state(self, state: BodyState, ids: Ids = None) -> None:
        """Set environments ``ids`` (default all) to ``state`` (batch ``len(ids)``), PD targets holding its pose."""
        idx = self._ids(ids)
        if state.batch_size != idx.numel():
            raise ConfigError(f"set_state: state has batch {state.batch_size}, but {idx.numel()} env ids were given")
        if idx.numel() == 0:
            return
        s = {k: v.detach().cpu().double().numpy() for k, v in state.as_dict().items()}
        self._put(self._qpos, idx, self.map.qpos(s["root_pos"], s["root_rot"], s["dof_pos"]))
        self._put(self._qvel, idx, self.map.qvel(s["root_rot"], s["root_lin_vel"], s["root_ang_vel"], s["dof_vel"]))
        self._warm[idx] = 0.0
        self._put(self._ctrl, idx, self.map.ctrl(s["dof_pos"]))
        self._forward()

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The simulation state of every environment, on the CPU (``qpos``, ``qvel``, ``ctrl``, warm start, time)."""
        pairs = (("qpos", self._qpos), ("qvel", self._qvel), ("ctrl", self._ctrl), ("warm", self._warm),
                 ("time", self._time))  # fmt: skip
        return {k: v.detach().cpu().clone() for k, v in pairs}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`state_dict` output; positions, contacts and sensors are recomputed from it."""
        if tuple(state["qpos"].shape) != tuple(self._qpos.shape):
            raise ConfigError(
                f"simulator state has qpos of shape {tuple(state['qpos'].shape)}, this simulator "
                f"{tuple(self._qpos.shape)} (another model or number of environments)"
            )
        for k, v in (("qpos", self._qpos), ("qvel", self._qvel), ("ctrl", self._ctrl), ("warm", self._warm),
                     ("time", self._time)):  # fmt: skip
            v.copy_(state[k].to(v.dtype))
        self._forward()

    def set_root_state(self, state: BodyState, ids: Ids = None) -> None:
        """Overwrite only the root's pose and velocity (joints keep theirs); body poses update at the next step."""
        idx = self._ids(ids)
        if state.batch_size != len(idx):
            raise ConfigError(f"set_root_state: state has batch {state.batch_size}, but {len(idx)} env ids were given")
        s = {k: getattr(state, k).detach().cpu().double().numpy() for k in ("root_pos", "root_rot", "root_lin_vel",
                                                                            "root_ang_vel")}  # fmt: skip
        qa, va = self.map.root_qadr, self.map.root_vadr
        rot = s["root_rot"] / np.linalg.norm(s["root_rot"], axis=-1, keepdims=True)
        q = self._qpos[idx]
        q[:, qa : qa + 3] = torch.as_tensor(s["root_pos"], dtype=q.dtype)
        q[:, qa + 3 : qa + 7] = torch.as_tensor(rot, dtype=q.dtype)
        full = self.map.qvel(s["root_rot"], s["root_lin_vel"], s["root_ang_vel"], np.zeros((idx.numel(), self.num_dof)))
        v = self._qvel[idx]
        v[:, va : va + 6] = torch.as_tensor(full[:, va : va + 6], dtype=v.dtype)
        self._qpos[idx], self._qvel[idx] = q.to(self.device), v.to(self.device)

    def get_state(self, ids: Ids = None) -> BodyState:
        """The :class:`BodyState` of environments ``ids`` (default all) on :attr:`out_device`, after the last step."""
        rows = slice(None) if ids is None else self._ids(ids)
        root_pos, root_rot, dof_pos = self.map.root_and_dofs(self._qpos[rows].double())
        lin, ang, dof_vel = self.map.velocities(root_rot, self._qvel[rows].double())
        body_pos = self._xpos[rows][:, self._body]
        body_rot = self._xquat[rows][:, self._body]
        out = (root_pos, root_rot, lin, ang, dof_pos, dof_vel, body_pos, body_rot)
        return BodyState(*(x.to(self.out_device, self.dtype) for x in out))

    def body_contact(self, ids: Ids = None) -> torch.Tensor:
        """``[n, nbody]`` bool: body in contact with the floor (one contact sensor per body)."""
        if self._sensor is None:
            raise ConfigError("body_contact needs MJCFConfig(contact_sensors=True)")
        rows = slice(None) if ids is None else self._ids(ids)
        return (self._sensor[rows] > 0).to(self.out_device)

    def com(self) -> torch.Tensor:
        """``[N, 3]`` whole-body centre of mass of every environment (the subtree COM of the root body)."""
        return self._subtree_com[:, self.map.body_ids[0]].to(self.out_device, self.dtype)

    # ------------------------------------------------------------------ stepping

    def _substeps(self, nstep: int) -> None:
        wp, mjw = self._wp, self._mjw
        with wp.ScopedDevice(self.wp_device):
            if not (self._use_graph and nstep == self.substeps):
                for _ in range(nstep):
                    mjw.step(self.m, self.d)
                return
            if self._graph is None:
                mjw.step(self.m, self.d)  # the first launch compiles every kernel; a capture must not
                with wp.ScopedCapture() as capture:
                    for _ in range(nstep):
                        mjw.step(self.m, self.d)
                self._graph = capture.graph
                for _ in range(nstep - 1):  # that step plus the recording's launches: nstep in all
                    mjw.step(self.m, self.d)
                return
            wp.capture_launch(self._graph)

    def step(self, targets: torch.Tensor | np.ndarray, substeps: int | None = None) -> SimStep:
        """Advance every environment by one control period under PD targets ``[N, ndof]`` (any device)."""
        nstep = self.substeps if substeps is None else int(substeps)
        if nstep < 1:
            raise ConfigError(f"step: substeps must be >= 1, got {substeps}")
        tgt = torch.as_tensor(targets).detach().to(self.device, torch.float64)
        if tuple(tgt.shape) != (self.num_envs, self.num_dof):
            raise ConfigError(f"step: targets must be [{self.num_envs}, {self.num_dof}], got {list(tgt.shape)}")
        bad_input = ~torch.isfinite(tgt).all(dim=1)
        tgt = torch.where(torch.isfinite(tgt), tgt, 0.0)
        ctrl = torch.zeros(self.num_envs, self._ctrl.shape[1], dtype=torch.float64, device=self.device)
        ctrl[:, self._ctrl_cols] = tgt[:, self._dof_has_ctrl]
        self._ctrl.copy_(ctrl)
        self._substeps(nstep)
        with self._wp.ScopedDevice(self.wp_device):  # as BatchSim's stage=mjSTAGE_POS: poses after the step
            self._mjw.fwd_position(self.m, self.d)
            self._mjw.sensor_pos(self.m, self.d)
        failed = bad_input | ~torch.isfinite(self._qpos).all(dim=1) | ~torch.isfinite(self._qvel).all(dim=1)
        failed |= self._qvel.abs().amax(dim=1) > self.max_speed
        if bool(failed.any()):
            self.reset(torch.nonzero(failed).squeeze(-1).cpu())
        contact = (
            self.body_contact()
            if self._sensor is not None
            else torch.zeros(self.num_envs, self.skeleton.num_bodies, dtype=torch.bool, device=self.out_device)
        )
        fallen = (contact & self._non_foot).any(dim=1)
        return SimStep(state=self.get_state(), body_contact=contact, fallen=fallen, failed=failed.to(self.out_device))
