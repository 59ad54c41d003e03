"""Gains, frames, signs and joint maps together: PD servos track a reference with the root driven.

The root's pose and velocity are set from the clip at every physics step (1/600 s); PD targets
are the reference pose at the end of each control period (30 Hz). With a wrong axis, sign or
joint map the body positions drift by tens of centimetres; right, walk stays within a few.
"""

import numpy as np
import torch

from ampkit.motion.library import MotionLibrary
from ampkit.sim import BatchSim
from ampkit.state import BodyState

CLIPS = ["humanoid3d_walk", "humanoid3d_run", "humanoid3d_spinkick"]
SECONDS = 2.0


def _track(sim: BatchSim, lib: MotionLibrary, seconds: float) -> np.ndarray:
    """``[T, n]`` root-relative body position error (mean over bodies) at every physics step.

    ``sim``: a BatchSim, or anything with its interface (WarpSim, in test_warp_sim.py).
    """
    n = lib.num_clips
    ids = torch.arange(n)
    dt = 1.0 / sim.sim_hz
    steps = int(round(seconds * sim.sim_hz))
    times = torch.arange(steps + 1, dtype=torch.float64) * dt
    ref = lib.sample(ids.repeat(steps + 1), times.repeat_interleave(n))  # [(T+1) * n], time-major

    def at(k: int) -> BodyState:
        return ref.index(slice(k * n, (k + 1) * n))

    sim.set_state(at(0))
    errs = []
    for k in range(steps):
        if k % sim.substeps == 0:
            targets = at(min(k + sim.substeps, steps)).dof_pos
        sim.set_root_state(at(k))
        s = sim.step(targets, substeps=1).state
        r = at(k + 1)
        rel_sim = s.body_pos - s.root_pos[:, None]
        rel_ref = (r.body_pos - r.root_pos[:, None]).to(s.body_pos)  # the simulator's dtype and device
        errs.append((rel_sim - rel_ref).norm(dim=-1).mean(dim=1).cpu().numpy())
    return np.stack(errs)


def _upright_seconds(sim: BatchSim, lib: MotionLibrary, seconds: float) -> np.ndarray:
    """Open-loop replay from the first frame, root free: time until a non-foot body touches the floor."""
    n = lib.num_clips
    ids = torch.arange(n)
    sim.set_state(lib.sample(ids, torch.zeros(n, dtype=torch.float64)))
    up = np.full(n, seconds)
    done = np.zeros(n, dtype=bool)
    for k in range(int(seconds * sim.control_hz)):
        t = (k + 1) * sim.control_dt
        out = sim.step(lib.sample(ids, torch.full((n,), t, dtype=torch.float64)).dof_pos)
        fell = out.fallen.numpy() & ~done
        up[fell] = t
        done |= fell
    return up


def test_tracking_walk_under_5cm_and_report() -> None:
    lib = MotionLibrary(CLIPS, dtype=torch.float64)
    sim = BatchSim("humanoid", len(CLIPS), control_hz=30, sim_hz=600, threads=1, dtype=torch.float64)
    err = _track(sim, lib, SECONDS)
    mean = err.mean(axis=0)
    up = _upright_seconds(sim, lib, 3.0)
    print(
        f"\ntracking error over {SECONDS} s (cm): "
        + ", ".join(f"{c.removeprefix('humanoid3d_')} {100 * e:.2f}" for c, e in zip(CLIPS, mean, strict=True))
        + "\nopen-loop upright time (s): "
        + ", ".join(f"{c.removeprefix('humanoid3d_')} {u:.2f}" for c, u in zip(CLIPS, up, strict=True))
    )
    assert np.isfinite(err).all()
    assert mean[0] < 0.05, f"walk tracking error {100 * mean[0]:.2f} cm >= 5 cm"
    # Not a loose pass: the error is measured, it is not zero (the servos lag the reference).
    assert mean[0] > 0.005


def replay_from_rsi(armature: float, sim_hz: float = 600.0, n: int = 64) -> tuple[np.ndarray, np.ndarray, float]:
    """Walk from ``n`` RSI states stepped 8 control steps toward the clip's next poses.

    Returns ``(sim rms [ndof], clip rms [ndof], body error)``: per-DoF joint speed rms (rad/s) of the
    simulation and of the clip at the same times, and the mean body position error (m).
    """
    from ampkit.characters.mjcf import MJCFConfig

    lib = MotionLibrary(["humanoid3d_walk"])
    sim = BatchSim("humanoid", n, 30, sim_hz, threads=1, mjcf=MJCFConfig(armature=armature))
    gen = torch.Generator().manual_seed(1)
    clips = lib.sample_clips(n, gen)
    t = lib.sample_times(clips, gen)
    sim.set_state(lib.sample(clips, t))
    sim_sq, ref_sq, err = torch.zeros(sim.num_dof), torch.zeros(sim.num_dof), 0.0
    for _ in range(8):
        t = t + sim.control_dt
        ref = lib.sample(clips, t)
        state = sim.step(ref.dof_pos).state
        sim_sq += state.dof_vel.double().square().mean(dim=0) / 8
        ref_sq += ref.dof_vel.double().square().mean(dim=0) / 8
        err += float((state.body_pos - ref.body_pos).norm(dim=-1).mean()) / 8
    return sim_sq.sqrt().numpy(), ref_sq.sqrt().numpy(), err


def test_joint_speeds_do_not_chatter() -> None:
    """With the default armature, no DoF moves much faster than the clip; without it the feet chatter.

    Measured: without armature the fastest DoF (an ankle) runs at ~15 rad/s rms against ~1.4 in the
    clip, a difference a discriminator separates perfectly; with 0.01 kg m^2 every DoF is below
    twice the clip's speed plus 0.5 rad/s.
    """
    sim_rms, ref_rms, _ = replay_from_rsi(armature=0.01)
    ratio = sim_rms / (2.0 * ref_rms + 0.5)
    worst = int(ratio.argmax())
    assert ratio.max() < 1.0, f"DoF {worst} at {sim_rms[worst]:.2f} rad/s rms (clip {ref_rms[worst]:.2f})"
    chatter, ref0, _ = replay_from_rsi(armature=0.0)
    assert (chatter / (2.0 * ref0 + 0.5)).max() > 3.0  # the failure this default prevents is real
