"""Domain randomisation written into BatchSim's per-env models changes the physics as configured."""

import numpy as np
import pytest
import torch

from ampkit.envs.randomization import DomainRandomizationConfig, Range, sample_parameters
from ampkit.motion.library import MotionLibrary
from ampkit.sim import BatchSim
from ampkit.sim.randomize import apply_randomization


def make_sim(n):
    sim = BatchSim("humanoid", n, threads=1)
    lib = MotionLibrary(["humanoid3d_walk"])
    sim.set_state(lib.sample(torch.zeros(n, dtype=torch.long), torch.full((n,), 0.3)))
    return sim


MASK = np.zeros(8, dtype=bool)
MASK[[1, 4, 6]] = True


@pytest.mark.parametrize(
    "given",
    [np.array([1, 4, 6]), [6, 1, 4], MASK, torch.tensor([4, 6, 1])],
    ids=["array", "unsorted", "mask", "tensor"],
)
def test_parameters_land_in_the_per_env_models(given):
    sim = make_sim(8)
    cfg = DomainRandomizationConfig(friction=Range(0.2, 1.5), mass_scale=Range(0.5, 1.5), pd_gain_scale=Range(0.5, 2.0))
    p = sample_parameters(cfg, 8, sim.skeleton.num_bodies, generator=torch.Generator().manual_seed(0))
    ids = np.array([1, 4, 6])
    apply_randomization(sim, p, given)  # any form BatchSim takes: a mask once wrote envs 0 and 1
    m, b = sim.model, sim.batch
    fr, mass, inertia, gain, bias = (
        b.expanded(k) for k in ("geom_friction", "body_mass", "body_inertia", "actuator_gainprm", "actuator_biasprm")
    )
    bodies = np.asarray(sim.map.body_ids)
    for i in range(8):
        if i in ids:
            np.testing.assert_allclose(fr[i, :, 0], float(p.friction[i]), rtol=1e-6)
            scale = p.mass_scale[i].double().numpy()
            np.testing.assert_allclose(mass[i, bodies], m.body_mass[bodies] * scale, rtol=1e-6)
            np.testing.assert_allclose(inertia[i, bodies], m.body_inertia[bodies] * scale[:, None], rtol=1e-6)
            k = float(p.pd_gain_scale[i])
            np.testing.assert_allclose(gain[i, :, 0], m.actuator_gainprm[:, 0] * k, rtol=1e-6)
            np.testing.assert_allclose(bias[i, :, 1:3], m.actuator_biasprm[:, 1:3] * k, rtol=1e-6)
        else:  # untouched envs keep the nominal model
            np.testing.assert_array_equal(fr[i], m.geom_friction)
            np.testing.assert_array_equal(mass[i], m.body_mass)
            np.testing.assert_array_equal(gain[i], m.actuator_gainprm)
    # set_const ran: the subtree mass of the root follows the scaled masses.
    total = b.expanded("body_subtreemass")
    assert abs(total[ids[0], bodies[0]] - mass[ids[0], bodies].sum()) < 1e-6


def test_low_friction_lets_the_stance_foot_slide():
    sim = make_sim(2)
    p = sample_parameters(DomainRandomizationConfig(friction=Range(0.02, 0.02)), 2, sim.skeleton.num_bodies)
    p.friction[1] = 2.0
    apply_randomization(sim, p)
    state = sim.get_state()
    state.root_lin_vel[:] = torch.tensor([0.0, 1.0, 0.0])  # a sideways shove
    state.root_ang_vel[:] = 0.0
    state.dof_vel[:] = 0.0
    sim.set_state(state)
    s0 = sim.get_state()
    foot = sim.skeleton.body_index("right_ankle")  # the stance foot at t = 0.3 s of the walk
    for _ in range(6):  # 0.2 s
        step = sim.step(s0.dof_pos)
    slide = (step.state.body_pos[:, foot, :2] - s0.body_pos[:, foot, :2]).norm(dim=-1)
    # Measured: 0.19 m on ice (0.02) against 0.05 m at friction 2.
    assert slide[0] > 2.5 * slide[1], slide


def test_stronger_gains_hold_a_step_target_closer():
    sim = make_sim(2)
    p = sample_parameters(DomainRandomizationConfig(pd_gain_scale=Range(0.1, 0.1)), 2, sim.skeleton.num_bodies)
    p.pd_gain_scale[1] = 1.0
    apply_randomization(sim, p)
    state = sim.get_state()
    state.dof_vel[:] = 0.0
    sim.set_state(state)
    start = sim.get_state().dof_pos.clone()
    for _ in range(10):  # 1/3 s toward targets 0.3 rad away
        step = sim.step(start + 0.3)
    err = (step.state.dof_pos - start - 0.3).abs().mean(-1)
    # Measured (armature 0.01): 0.111 rad off at 10% gains against 0.017 rad at full gains.
    assert err[1] < 0.05 and err[0] > 3.0 * err[1], err
