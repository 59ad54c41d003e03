"""BatchSim read-outs: foot forces carry the weight, PD torques follow the servo law, foot heights and speeds."""

import mujoco
import numpy as np
import pytest
import torch

from ampkit.errors import ConfigError
from ampkit.motion.library import MotionLibrary
from ampkit.sim import BatchSim

G = 9.81  # MuJoCo's default gravity


def _hold(sim: BatchSim) -> np.ndarray:
    """PD targets that hold each environment's current pose."""
    return sim.map.root_and_dofs(sim.batch.bind("qpos"))[2].numpy()


def test_standing_feet_carry_the_whole_weight_at_half_foot_height() -> None:
    sim = BatchSim("humanoid", 3, threads=1, readouts=True, dtype=torch.float64)
    for _ in range(30):  # one second holding the standing pose
        out = sim.step(_hold(sim))
    assert not out.fallen.any() and out.readouts is not None
    r = out.readouts
    weight = float(sim.model.body_mass.sum()) * G  # 45 kg humanoid: 441.45 N
    assert r.foot_force.shape == (3, 2, 3) and r.joint_torque.shape == (3, 28)
    np.testing.assert_allclose(r.foot_normal_force.sum(1).numpy(), weight, rtol=0.02)
    assert (r.foot_normal_force > 0.3 * weight).all()  # both feet share it
    assert (r.foot_force[..., :2].norm(dim=-1) < 0.01 * weight).all()  # no sideways load at rest
    np.testing.assert_allclose(r.foot_force_magnitude.numpy(), r.foot_normal_force.numpy(), rtol=1e-3)
    # The foot boxes' half height along world z, from an independent MjData at the standing pose.
    d = mujoco.MjData(sim.model)
    mujoco.mj_forward(sim.model, d)
    half = [
        float(np.abs(d.geom_xmat[g].reshape(3, 3)[2]) @ sim.model.geom_size[g]) for g in sim._foot_geoms
    ]  # 0.0275 m
    np.testing.assert_allclose(r.foot_height.numpy(), np.broadcast_to(half, (3, 2)), atol=2e-3)
    assert (r.foot_speed < 1e-2).all()


def test_hinge_torque_is_the_pd_law_and_is_clamped() -> None:
    sim = BatchSim("humanoid", 4, threads=1, readouts=True, dtype=torch.float64)
    lib = MotionLibrary(["humanoid3d_walk"], dtype=torch.float64)
    state = lib.sample(torch.zeros(4, dtype=torch.long), torch.tensor([0.1, 0.3, 0.5, 0.7], dtype=torch.float64))
    sim.set_state(state)
    b = sim.skeleton.body_index("right_knee")
    dof, joint = int(sim.skeleton.dof_offsets[b]), sim.skeleton.joint_names[b]
    pd = sim.spec.pd_for(joint)
    q0, qd0 = state.dof_pos[:, dof].numpy(), state.dof_vel[:, dof].numpy()
    targets = state.dof_pos.numpy().copy()
    # Small errors stay inside the limit; the last env's target is far enough to saturate.
    targets[:, dof] = q0 + np.array([0.05, -0.1, 0.2, -40.0 * pd.torque_limit / pd.kp])
    out = sim.step(targets, substeps=1)  # one substep: the torque is computed at exactly (q0, qd0)
    assert out.readouts is not None
    tau = out.readouts.joint_torque[:, dof].numpy()
    want = np.clip(pd.kp * (targets[:, dof] - q0) - pd.kd * qd0, -pd.torque_limit, pd.torque_limit)
    assert abs(want[3]) == pd.torque_limit and np.all(np.abs(want[:3]) < pd.torque_limit)
    np.testing.assert_allclose(tau, want, rtol=1e-9, atol=1e-9)
    # Every servo respects its limit (ball joints: the norm of their 3 torques).
    skel = sim.skeleton
    for name, kind, off in zip(skel.joint_names, skel.joint_kinds, skel.dof_offsets, strict=True):
        if kind in ("ball", "hinge"):
            k = 3 if kind == "ball" else 1
            norm = out.readouts.joint_torque[:, off : off + k].norm(dim=-1)
            assert (norm <= sim.spec.pd_for(name).torque_limit * (1 + 1e-9)).all()


def test_foot_speed_is_the_finite_difference_of_foot_position() -> None:
    sim = BatchSim("humanoid", 2, threads=1, readouts=True, dtype=torch.float64)
    s = sim.get_state()
    s.root_pos[:, 2] += 0.2  # airborne: no contact forces
    s.root_lin_vel[:] = torch.tensor([[0.7, -0.3, 0.0], [0.0, 0.0, 0.0]], dtype=torch.float64)
    s.root_ang_vel[:] = torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]], dtype=torch.float64)
    sim.set_state(s)
    r0 = sim.readouts()
    xpos = sim.batch.bind("geom_xpos")
    p0 = xpos[:, sim._foot_geoms].copy()
    sim.step(_hold(sim), substeps=1)
    fd = np.linalg.norm((xpos[:, sim._foot_geoms] - p0)[..., :2], axis=-1) * sim.sim_hz
    np.testing.assert_allclose(r0.foot_speed.numpy(), fd, rtol=5e-3)
    assert float(r0.foot_speed[1].min()) > 0.1  # a pure spin moves the feet too
    np.testing.assert_allclose(r0.foot_force.numpy(), 0.0, atol=1e-9)


def test_readouts_do_not_change_the_physics_and_are_off_by_default() -> None:
    def run(readouts: bool) -> np.ndarray:
        sim = BatchSim("humanoid", 3, threads=1, readouts=readouts, dtype=torch.float64)
        lib = MotionLibrary(["humanoid3d_walk"], dtype=torch.float64)
        g = torch.Generator().manual_seed(0)
        ids = lib.sample_clips(3, g)
        sim.set_state(lib.sample(ids, lib.sample_times(ids, g)))
        rng = np.random.default_rng(1)
        out = []
        for _ in range(10):
            res = sim.step(_hold(sim) + rng.uniform(-0.3, 0.3, (3, sim.num_dof)))
            assert (res.readouts is not None) == readouts
            out.append(np.concatenate([sim.batch.bind("qpos"), res.body_contact.numpy()], axis=1))
        return np.stack(out)

    np.testing.assert_array_equal(run(True), run(False))
    with pytest.raises(ConfigError, match="readouts=True"):
        BatchSim("humanoid", 1, threads=1).readouts()
    quad = BatchSim("laikago", 2, threads=1, readouts=True)
    r = quad.step(_hold(quad)).readouts
    n_feet = len(quad.spec.foot_bodies)
    assert r is not None and r.foot_force.shape == (2, n_feet, 3) and r.foot_height.shape == (2, n_feet)


@pytest.mark.parametrize("threads", [1, 2])
def test_readouts_after_a_restored_state_are_the_restored_envs_own(threads: int) -> None:
    # env 0 lifted 0.5 m and spinning at 3 rad/s (no foot force, moving feet), env 1 standing on its feet
    a = BatchSim("humanoid", 2, threads=threads, readouts=True, dtype=torch.float64)
    s = a.get_state()
    s.root_pos[0, 2] += 0.5
    s.root_ang_vel[0] = torch.tensor([0.0, 0.0, 3.0])
    a.set_state(s)
    b = BatchSim("humanoid", 2, threads=threads, readouts=True, dtype=torch.float64)
    b.load_state_dict(a.state_dict())
    ra, rb = a.readouts(), b.readouts()
    assert float(ra.foot_normal_force[0].abs().max()) == 0.0 and float(ra.foot_speed[0].min()) > 0.1
    for field in ("foot_force", "foot_speed", "foot_height", "joint_torque"):
        torch.testing.assert_close(getattr(rb, field), getattr(ra, field), atol=1e-9, rtol=0, msg=field)
