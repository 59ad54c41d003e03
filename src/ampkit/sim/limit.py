"""The physics limit, measured on the states a trainer simulates: single-thread ``mj_step`` from RSI states.

The physical limit of a run is (cores) x (the raw single-thread control-step rate of the same
model on the same cores). That rate depends on the state: the standing default pose has about 8
foot contacts, walk states about 2, and a contact-heavy state steps more slowly. A limit measured
on the standing pose is therefore understated, and every "fraction of the limit" against it
overstated (DESIGN section 7). :func:`rsi_control_rate` measures it on the states training
actually visits: reference-state initialisation (RSI) at random phases of the run's clips, the PD
targets tracking the reference pose (as a policy imitating it would), a fresh RSI state every
``segment_steps`` control steps (about 1 s) or earlier when a non-foot body touches the floor
(the trainer's early termination). :func:`standing_control_rate` is the old method, kept so that
the two can be shown side by side; :func:`compare_control_rates` runs both alternately in short
chunks, so that other jobs' load falls on both alike and their ratio means something.

Only ``mujoco.mj_step`` calls are timed (one ``MjData``, one thread, ``nstep = substeps`` per
control step); preparing the states and the per-step contact check are not. The states come
from a :class:`BatchSim` through its public :meth:`BatchSim.set_state` / :meth:`BatchSim.qpos` /
:meth:`BatchSim.qvel` / :meth:`BatchSim.ctrl`; the environments used are overwritten.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ampkit.errors import ConfigError
from ampkit.motion.library import MotionLibrary
from ampkit.sim.batch_sim import BatchSim


@dataclass(frozen=True)
class ControlRate:
    """A single-thread control-step rate and what was simulated while measuring it."""

    states: str
    """Which states were stepped: ``"rsi"`` (reference-state initialisation) or ``"standing"``."""
    control_steps_per_s: float
    """Control steps (``substeps`` x ``mj_step``) per second of ``mj_step`` time, one thread."""
    mj_steps_per_s: float
    """``control_steps_per_s * substeps``."""
    mean_ncon: float
    """Mean number of active contacts (``MjData.ncon``) after each control step."""
    control_steps: int
    """Control steps timed."""
    segments: int
    """Restarts from a start state (each segment begins at one)."""
    falls: int
    """Segments ended early because a non-foot body touched the floor."""
    seconds: float
    """Seconds spent inside ``mj_step``."""
    cpu_share: float
    """Thread CPU seconds per wall second over the measurement: near 1 when the core was this thread's,
    below it when other jobs took the core (then the rate is not the machine's)."""
    start_root_height: np.ndarray
    """``[segments]`` root height (m) at the start of each segment, as set (the RSI reference's)."""
    substeps: int
    """``mj_step`` calls per control step."""


@dataclass(frozen=True)
class Starts:
    """Start states and their PD controls for the timed loop (MuJoCo layout, float64)."""

    qpos: np.ndarray
    """``[n, nq]`` positions."""
    qvel: np.ndarray
    """``[n, nv]`` velocities."""
    ctrl: np.ndarray
    """``[n, steps, nu]`` controls for each control step of a segment."""
    terminates: np.ndarray
    """``[n]`` bool: a segment from this start ends when a body it may not touch the floor with does."""
    ground_ok: np.ndarray
    """``[n, nbody]`` bool over MuJoCo bodies: those that may touch the floor from each start (the world,
    the feet and what the start's clip itself puts there, as training judges falls)."""


def _mujoco_bodies(sim: BatchSim, skeleton_ok: np.ndarray) -> np.ndarray:
    """``[C, B]`` skeleton-order ground bodies as ``[C, nbody]`` over MuJoCo's bodies, the world (floor) included."""
    ok = np.zeros((skeleton_ok.shape[0], sim.model.nbody), dtype=bool)
    ok[:, 0] = True
    ok[:, np.asarray(sim.map.body_ids)] = skeleton_ok
    return ok


def rsi_starts(
    sim: BatchSim,
    lib: MotionLibrary,
    num: int,
    segment_steps: int = 30,
    seed: int = 0,
    track: bool = True,
    end_on_fall: bool | Sequence[bool] = True,
    ground_margin: float = 0.03,
) -> Starts:
    """``num`` RSI start states at random clips (by the library's weights) and uniform random phases.

    Each is set through ``sim.set_state`` (environments ``0 .. sim.num_envs - 1``, overwritten, in
    chunks) and read back with :meth:`BatchSim.qpos` / :meth:`BatchSim.qvel` / :meth:`BatchSim.ctrl`.

    Args:
        sim: a simulator of the library's character (the model to time is ``sim.model``).
        lib: the run's reference clips.
        num: number of start states.
        segment_steps: control steps per segment (controls are prepared for that many).
        seed: seed of the clip and phase draws.
        track: PD targets of control step ``k`` = the reference pose at ``t0 + (k + 1) * dt`` (the pose
            due at the end of the step); False: hold the start pose throughout.
        end_on_fall: early termination per clip of ``lib`` (or one flag for all).
        ground_margin: a body the clip brings this close (m) to the floor may touch it, as in training
            (``CharacterEnvConfig.ground_margin``, :func:`ampkit.sim.ground.clip_ground_bodies`).

    Returns:
        The :class:`Starts`.
    """
    from ampkit.sim.ground import clip_ground_bodies

    if num < 1 or segment_steps < 1:
        raise ConfigError(f"rsi_starts: num and segment_steps must be >= 1, got {num}, {segment_steps}")
    if lib.character.name != sim.spec.name:
        raise ConfigError(f"clips animate {lib.character.name!r}, the simulator is {sim.spec.name!r}")
    flags = np.broadcast_to(np.asarray(end_on_fall, dtype=bool), (lib.num_clips,))
    g = torch.Generator().manual_seed(seed)
    clips = lib.sample_clips(num, g)
    times = lib.sample_times(clips, g)
    qpos, qvel, hold = [], [], []
    m = sim.num_envs
    for a in range(0, num, m):
        c, t = clips[a : a + m], times[a : a + m]
        ids = np.arange(c.numel())
        sim.set_state(lib.sample(c, t), ids)
        qpos.append(sim.qpos(ids))
        qvel.append(sim.qvel(ids))
        hold.append(sim.ctrl(ids))
    if track:
        k = torch.arange(1, segment_steps + 1, dtype=torch.float64)
        ahead = (times[:, None] + k[None, :] * sim.control_dt).reshape(-1)
        dof = lib.sample(clips.repeat_interleave(segment_steps), ahead).dof_pos.double().numpy()
        ctrl = sim.map.ctrl(dof).reshape(num, segment_steps, -1)
    else:
        ctrl = np.repeat(np.concatenate(hold)[:, None], segment_steps, axis=1)
    ok = _mujoco_bodies(sim, clip_ground_bodies(sim, lib.clips, ground_margin).numpy())
    drawn = clips.cpu().numpy()
    return Starts(np.concatenate(qpos), np.concatenate(qvel), ctrl, flags[drawn].copy(), ok[drawn])


def standing_starts(sim: BatchSim, segment_steps: int = 60) -> Starts:
    """The old method's one start: the standing default pose at rest, PD targets holding it, no early end.

    Sets environment 0 of ``sim`` to it (``sim.reset``) and reads it back.
    """
    sim.reset([0])
    ctrl = np.repeat(sim.ctrl([0])[:, None], segment_steps, axis=1)
    feet = np.zeros((1, sim.skeleton.num_bodies), dtype=bool)
    feet[0, [sim.skeleton.body_index(n) for n in sim.spec.foot_bodies]] = True
    return Starts(sim.qpos([0]), np.zeros((1, sim.model.nv)), ctrl, np.zeros(1, dtype=bool), _mujoco_bodies(sim, feet))


class _Timer:
    """Steps segments from ``starts`` one after another on one ``MjData``; resumable, stats accumulate."""

    def __init__(self, sim: BatchSim, starts: Starts, label: str) -> None:
        import mujoco

        self.mujoco = mujoco
        self.model: Any = sim.model
        self.data: Any = mujoco.MjData(self.model)
        self.starts, self.label, self.substeps = starts, label, sim.substeps
        self.root_z = sim.map.root_qadr + 2
        self.geom_body = np.asarray(self.model.geom_bodyid)
        self.seg, self.k, self.steps, self.falls, self.ncon = -1, 0, 0, 0, 0
        self.step_s, self.wall_s, self.cpu_s = 0.0, 0.0, 0.0
        self.heights: list[float] = []
        self._restart()

    def _restart(self) -> None:
        self.seg += 1
        i = self.seg % self.starts.qpos.shape[0]  # cycles through the starts if the run outlasts them
        d = self.data
        d.qpos[:] = self.starts.qpos[i]
        d.qvel[:] = self.starts.qvel[i]
        d.qacc_warmstart[:] = 0.0
        d.time = 0.0
        self.k = 0
        self.heights.append(float(d.qpos[self.root_z]))

    def _fallen(self) -> bool:
        d = self.data
        if d.ncon == 0:
            return False
        b = self.geom_body[np.asarray(d.contact.geom)[: d.ncon]]  # [ncon, 2] body of each geom
        floor = (b[:, 0] == 0) | (b[:, 1] == 0)
        other = np.where(b[:, 0] == 0, b[:, 1], b[:, 0])
        allowed = self.starts.ground_ok[self.seg % self.starts.ground_ok.shape[0]]
        return bool((floor & ~allowed[other]).any())

    def run(self, seconds: float) -> None:
        """Step for about ``seconds`` of ``mj_step`` time more."""
        mj_step, model, d, nstep = self.mujoco.mj_step, self.model, self.data, self.substeps
        ctrl, ends = self.starts.ctrl, self.starts.terminates
        steps_per_seg = ctrl.shape[1]
        spent = 0.0
        w0, c0 = time.perf_counter(), time.thread_time()
        while spent < seconds:
            i = self.seg % ctrl.shape[0]
            d.ctrl[:] = ctrl[i, self.k]
            t0 = time.perf_counter()
            mj_step(model, d, nstep=nstep)
            spent += time.perf_counter() - t0
            self.steps += 1
            self.k += 1
            self.ncon += int(d.ncon)
            fell = bool(ends[i]) and self._fallen()
            self.falls += int(fell)
            if fell or self.k >= steps_per_seg:
                self._restart()
        self.step_s += spent
        self.wall_s += time.perf_counter() - w0
        self.cpu_s += time.thread_time() - c0

    def result(self) -> ControlRate:
        rate = self.steps / max(self.step_s, 1e-12)
        segments = self.seg + (1 if self.k > 0 else 0)  # started and at least partly stepped
        return ControlRate(
            states=self.label,
            control_steps_per_s=rate,
            mj_steps_per_s=rate * self.substeps,
            mean_ncon=self.ncon / max(self.steps, 1),
            control_steps=self.steps,
            segments=segments,
            falls=self.falls,
            seconds=self.step_s,
            cpu_share=self.cpu_s / max(self.wall_s, 1e-12),
            start_root_height=np.asarray(self.heights[:segments]),
            substeps=self.substeps,
        )


def _num_starts(seconds: float, segment_steps: int) -> int:
    # Enough for about 2.5k control steps/s without cycling; at least 64 distinct phases.
    return max(64, int(np.ceil(seconds * 2500 / segment_steps)))


def rsi_control_rate(
    sim: BatchSim,
    lib: MotionLibrary,
    seconds: float = 3.0,
    segment_steps: int = 30,
    seed: int = 0,
    track: bool = True,
    end_on_fall: bool | Sequence[bool] = True,
) -> ControlRate:
    """Single-thread control steps/s of ``sim.model`` on RSI states of ``lib``'s clips (see :func:`rsi_starts`).

    Args:
        sim: a simulator of the run's character and model (its environments are overwritten).
        lib: the run's reference clips.
        seconds: ``mj_step`` time to measure.
        segment_steps: control steps from one RSI state before the next (30: 1 s at 30 Hz).
        seed: seed of the clip and phase draws.
        track: PD targets track the reference; False: hold the start pose.
        end_on_fall: end a segment early when a non-foot body touches the floor (per clip or for all).

    Returns:
        The rate and what was simulated (mean contacts, falls, start heights).
    """
    starts = rsi_starts(sim, lib, _num_starts(seconds, segment_steps), segment_steps, seed, track, end_on_fall)
    timer = _Timer(sim, starts, "rsi")
    timer.run(seconds)
    return timer.result()


def standing_control_rate(sim: BatchSim, seconds: float = 3.0, restart_every: int = 60) -> ControlRate:
    """The old limit: single-thread control steps/s from the standing default pose, restarted every 60 steps."""
    timer = _Timer(sim, standing_starts(sim, restart_every), "standing")
    timer.run(seconds)
    return timer.result()


def compare_control_rates(
    sim: BatchSim,
    lib: MotionLibrary,
    seconds: float = 3.0,
    chunk_seconds: float = 0.25,
    segment_steps: int = 30,
    seed: int = 0,
    end_on_fall: bool | Sequence[bool] = True,
    ground_margin: float = 0.03,
) -> tuple[ControlRate, ControlRate]:
    """``(standing, rsi)`` rates measured alternately in chunks of ``chunk_seconds``, ``seconds`` each.

    Alternating makes the two see the same machine load, so ``rsi / standing`` compares even on a
    shared machine; each keeps its own ``MjData`` and resumes where its last chunk stopped.
    ``end_on_fall`` and ``ground_margin`` judge falls as the run does (:func:`rsi_starts`).
    """
    if not (seconds > 0 and chunk_seconds > 0):
        raise ConfigError(
            f"compare_control_rates: seconds and chunk_seconds must be > 0, got {seconds}, {chunk_seconds}"
        )
    standing = _Timer(sim, standing_starts(sim), "standing")
    rsi = _Timer(
        sim,
        rsi_starts(
            sim, lib, _num_starts(seconds, segment_steps), segment_steps, seed, True, end_on_fall, ground_margin
        ),
        "rsi",
    )
    while standing.step_s < seconds or rsi.step_s < seconds:
        for t in (standing, rsi):
            if t.step_s < seconds:
                t.run(min(chunk_seconds, seconds - t.step_s))
    return standing.result(), rsi.result()
