"""BatchSim: equal to plain mj_step loops, deterministic at any thread count, states in and out, blow-ups, contacts."""

import math
import time

import mujoco
import numpy as np
import pytest
import torch

from ampkit import rotations as R
from ampkit.errors import ConfigError
from ampkit.motion.library import MotionLibrary
from ampkit.sim import BatchSim


def _random_targets(sim: BatchSim, rng: np.random.Generator, amp: float = 0.5) -> np.ndarray:
    return rng.uniform(-amp, amp, (sim.num_envs, sim.num_dof))


def _rsi(sim: BatchSim, clips: list[str], seed: int) -> None:
    lib = MotionLibrary(clips, dtype=torch.float64)
    g = torch.Generator().manual_seed(seed)
    ids = lib.sample_clips(sim.num_envs, g)
    sim.set_state(lib.sample(ids, lib.sample_times(ids, g)))


def _rollout(threads: int, seed: int, steps: int = 15) -> np.ndarray:
    sim = BatchSim("humanoid", 6, threads=threads, dtype=torch.float64)
    _rsi(sim, ["humanoid3d_walk", "humanoid3d_cartwheel"], seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        s = sim.step(_random_targets(sim, rng)).state
        out.append(torch.cat([s.root_pos, s.dof_pos, s.dof_vel, s.body_pos.flatten(1)], dim=1).numpy())
    return np.stack(out)


def test_batch_equals_plain_mj_step_loop_and_contacts_are_current() -> None:
    sim = BatchSim("humanoid", 5, threads=2, dtype=torch.float64)
    _rsi(sim, ["humanoid3d_cartwheel", "humanoid3d_roll"], seed=3)
    model = sim.model
    datas = [mujoco.MjData(model) for _ in range(sim.num_envs)]
    for i, d in enumerate(datas):
        d.qpos[:] = sim.batch.bind("qpos")[i]
        d.qvel[:] = sim.batch.bind("qvel")[i]
    body_of_geom = {int(g): k for k, b in enumerate(sim.map.body_ids) for g in np.flatnonzero(model.geom_bodyid == b)}
    rng = np.random.default_rng(0)
    seen_contacts = 0
    for _ in range(20):
        targets = _random_targets(sim, rng)
        out = sim.step(targets)
        ctrl = sim.map.ctrl(targets)
        for i, d in enumerate(datas):
            d.ctrl[:] = ctrl[i]
            mujoco.mj_step(model, d, nstep=sim.substeps)
            np.testing.assert_array_equal(sim.batch.bind("qpos")[i], d.qpos)
            # Contacts at the state after the step, computed independently.
            mujoco.mj_forward(model, d)
            want = np.zeros(sim.skeleton.num_bodies, dtype=bool)
            for c in d.contact[: d.ncon]:
                for g in (c.geom1, c.geom2):
                    if g in body_of_geom:
                        want[body_of_geom[g]] = True
            np.testing.assert_array_equal(out.body_contact[i].numpy(), want)
            seen_contacts += int(want.sum())
        # Body poses are those of the new state (stage=mjSTAGE_POS), not one substep behind.
        np.testing.assert_allclose(out.state.body_pos[-1].numpy(), datas[-1].xpos[sim.map.body_ids], atol=1e-12)
    assert seen_contacts > 20


def test_deterministic_for_a_seed_and_thread_count_independent() -> None:
    a = _rollout(threads=1, seed=7)
    b = _rollout(threads=1, seed=7)
    c = _rollout(threads=2, seed=7)
    d = _rollout(threads=2, seed=8)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    assert np.abs(a - d).max() > 0.01


def test_a_state_of_another_batch_size_is_refused() -> None:
    sim = BatchSim("humanoid", 3, threads=1)
    one = MotionLibrary(["humanoid3d_run"]).sample(torch.zeros(1, dtype=torch.long), torch.tensor([0.1]))
    before = sim.get_state()
    for setter in (sim.set_state, sim.set_root_state):  # set_root_state once spread one state over all three
        with pytest.raises(ConfigError, match="state has batch 1, but 3 env ids were given"):
            setter(one, [0, 1, 2])
    torch.testing.assert_close(sim.get_state().root_pos, before.root_pos, atol=0, rtol=0)


def test_set_state_subset_then_get_state_round_trip() -> None:
    sim = BatchSim("humanoid", 6, threads=1, dtype=torch.float64)
    before = sim.get_state()
    lib = MotionLibrary(["humanoid3d_run"], dtype=torch.float64)
    ref = lib.sample(torch.zeros(3, dtype=torch.long), torch.tensor([0.1, 0.3, 0.5], dtype=torch.float64))
    ids = torch.tensor([4, 1, 2])
    sim.set_state(ref, ids)
    got = sim.get_state(ids)
    for k in ("root_pos", "root_lin_vel", "root_ang_vel", "dof_vel", "body_pos"):
        torch.testing.assert_close(getattr(got, k), getattr(ref, k), atol=1e-9, rtol=0)
    assert (R.quat_mul(R.quat_conj(got.root_rot), ref.root_rot)[:, 0].abs() > 1 - 1e-12).all()
    q_got, q_ref = R.exp_map_to_quat(got.dof_pos[:, :3]), R.exp_map_to_quat(ref.dof_pos[:, :3])
    assert ((q_got * q_ref).sum(-1).abs() > 1 - 1e-12).all()
    untouched = sim.get_state(torch.tensor([0, 3, 5]))
    torch.testing.assert_close(untouched.body_pos, before.body_pos[[0, 3, 5]], atol=0, rtol=0)
    # World-frame root angular velocity survives MuJoCo's root-frame storage.
    qvel_ang = sim.batch.bind("qvel")[4, 3:6]
    np.testing.assert_allclose(
        R.quat_rotate(ref.root_rot[0].numpy(), qvel_ang), ref.root_ang_vel[0].numpy(), atol=1e-12
    )


def test_root_velocities_are_world_frame_in_physics() -> None:
    """Set world-frame root velocities on a tilted character in the air; one physics step moves it by them."""
    sim = BatchSim("humanoid", 1, threads=1, dtype=torch.float64)
    s = sim.get_state()
    s.root_pos[0, 2] = 5.0
    tilt = R.quat_from_axis_angle(torch.tensor([[1.0, 2.0, 0.5]]) / math.sqrt(5.25), torch.tensor([1.1]))
    s.root_rot[:] = R.quat_mul(tilt.double(), s.root_rot)
    s.root_lin_vel[:] = torch.tensor([[0.7, -0.4, 0.2]])
    s.root_ang_vel[:] = torch.tensor([[0.5, -1.5, 1.0]])
    sim.set_state(s)
    dt = 1.0 / sim.sim_hz
    s1 = sim.step(s.dof_pos, substeps=1).state
    lin = (s1.root_pos - s.root_pos) / dt
    ang = R.quat_angular_velocity(s.root_rot, s1.root_rot, dt)
    torch.testing.assert_close(lin, s.root_lin_vel + torch.tensor([[0, 0, -9.81 * dt]]).double(), atol=0.02, rtol=0)
    torch.testing.assert_close(ang, s.root_ang_vel, atol=0.02, rtol=0)
    torch.testing.assert_close(s1.root_ang_vel, s.root_ang_vel, atol=0.02, rtol=0)


def test_blow_up_is_reset_and_reported_others_untouched(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working directory
    clean = BatchSim("humanoid", 4, threads=1, dtype=torch.float64)
    hit = BatchSim("humanoid", 4, threads=1, dtype=torch.float64)
    targets = np.zeros((4, clean.num_dof))
    clean.step(targets)
    hit.step(targets)
    hit.batch.bind("qvel")[1, 10] = np.nan
    hit.batch.bind("qvel")[2, 7] = 5e3  # finite but far above max_speed
    a, b = clean.step(targets), hit.step(targets)
    assert b.failed.tolist() == [False, True, True, False]
    assert not a.failed.any()
    keep = [0, 3]
    torch.testing.assert_close(b.state.body_pos[keep], a.state.body_pos[keep], atol=0, rtol=0)
    np.testing.assert_array_equal(hit.batch.bind("qpos")[1], hit.default_qpos)
    assert torch.isfinite(b.state.dof_vel).all()
    assert not hit.step(targets).failed.any()
    # A second blow-up of the same environment is caught too (MuJoCo's own counter restarts at 1).
    hit.batch.bind("qvel")[1, 10] = np.inf
    assert hit.step(targets).failed.tolist() == [False, True, False, False]
    # A NaN action fails only its own environment.
    bad = targets.copy()
    bad[3, 0] = np.nan
    assert hit.step(bad).failed.tolist() == [False, False, False, True]


def test_fallen_means_a_non_foot_body_on_the_floor() -> None:
    sim = BatchSim("humanoid", 2, threads=1, dtype=torch.float64)
    standing = sim.get_state()
    lying = sim.get_state()
    # Lying on its back: root rotated -90 deg about the heading's y axis, root just above the floor.
    tilt = R.quat_from_axis_angle(torch.tensor([[0.0, 1.0, 0.0]], dtype=torch.float64), torch.tensor([-math.pi / 2]))
    lying.root_rot[1:] = R.quat_mul(tilt, lying.root_rot[1:])
    lying.root_pos[1, 2] = 0.08
    sim.set_state(lying.index(slice(1, 2)), [1])
    out = sim.step(standing.dof_pos)
    assert out.fallen.tolist() == [False, True]
    feet = [sim.skeleton.body_index(n) for n in sim.spec.foot_bodies]
    assert out.body_contact[0, feet].all()
    assert out.body_contact[1, sim.skeleton.body_index("root")]


@pytest.mark.parametrize(("name", "clip"), [("humanoid", None), ("laikago", "laikago_walk")])
def test_standing_pose_holds_under_pd(name: str, clip: str | None) -> None:
    """The humanoid's default pose, the Laikago's first walk frame at rest: PD holds them for 1 s."""
    sim = BatchSim(name, 1, threads=1, dtype=torch.float64)
    if clip is not None:
        s = MotionLibrary([clip], dtype=torch.float64).sample(torch.zeros(1, dtype=torch.long), torch.zeros(1))
        for k in ("root_lin_vel", "root_ang_vel", "dof_vel"):
            getattr(s, k).zero_()
        sim.set_state(s)
    s0 = sim.get_state()
    for _ in range(30):
        out = sim.step(s0.dof_pos)
    assert not out.failed.any() and not out.fallen.any()
    assert abs(float(out.state.root_pos[0, 2] - s0.root_pos[0, 2])) < 0.02
    assert float((out.state.dof_pos - s0.dof_pos).abs().max()) < 0.1


def _random_actions(name: str, num_envs: int, seconds: float) -> tuple[int, float]:
    sim = BatchSim(name, num_envs, threads=0)
    rng = np.random.default_rng(0)
    failed = 0
    t0 = time.perf_counter()
    for _ in range(int(seconds * sim.control_hz)):
        out = sim.step(_random_targets(sim, rng, amp=1.0))
        failed += int(out.failed.sum())
        assert all(torch.isfinite(v).all() for v in out.state.as_dict().values())
    return failed, time.perf_counter() - t0


def test_random_actions_64_envs_10s() -> None:
    failed, wall = _random_actions("humanoid", 64, 10.0)
    print(f"\nhumanoid 64 envs x 10 s random actions: {failed} resets, {wall:.1f} s wall")
    assert failed == 0


@pytest.mark.slow
def test_random_actions_256_envs_10s() -> None:
    """The issue's check: 1.5 M physics steps, 35-50 s of wall time on the 2 shared cores, hence slow."""
    failed, wall = _random_actions("humanoid", 256, 10.0)
    print(f"\nhumanoid 256 envs x 10 s random actions: {failed} resets, {wall:.1f} s wall")
    assert failed == 0


def test_random_actions_laikago() -> None:
    failed, _ = _random_actions("laikago", 16, 3.0)
    assert failed == 0


def _random_drops(ball_actuator: str, sim_hz: float, armature: float = 0.01) -> int:
    """20 reference poses from all humanoid clips, lifted 0.3 m and spun, under random targets for 3 s."""
    from ampkit.characters.mjcf import MJCFConfig
    from ampkit.motion.clip import shipped_clips

    mjcf = MJCFConfig(ball_actuator=ball_actuator, armature=armature)
    sim = BatchSim("humanoid", 20, 30, sim_hz, threads=0, mjcf=mjcf)
    lib = MotionLibrary([n for n in shipped_clips() if n.startswith("humanoid3d_")])
    g = torch.Generator().manual_seed(0)
    ids = lib.sample_clips(sim.num_envs, g)
    s = lib.sample(ids, lib.sample_times(ids, g))
    s.root_pos[:, 2] += 0.3
    s.root_ang_vel += 2.0 * torch.randn(sim.num_envs, 3, generator=g)
    sim.set_state(s)
    rng = np.random.default_rng(0)
    failed = np.zeros(sim.num_envs, dtype=bool)
    for _ in range(90):
        failed |= sim.step(_random_targets(sim, rng, amp=1.0)).failed.numpy()
    return int(failed.sum())


@pytest.mark.parametrize("ball_actuator", ["orientation", "position3"])
def test_pd_servos_stable_at_600hz_and_blow_up_at_120hz(ball_actuator, tmp_path, monkeypatch) -> None:
    """Measured: both ball-joint servos survive random drops at 1/600 s. At 1/120 s the default
    armature (0.01 kg m^2) keeps the orientation servo stable (0 of 20 blow up), while without it, or
    with three exp-map position servos, most drops blow up (the explicit stiffness term of the
    light feet); the blow-ups are caught and reset."""
    monkeypatch.chdir(tmp_path)
    assert _random_drops(ball_actuator, 600) == 0
    assert _random_drops(ball_actuator, 120, armature=0.0) >= 10
    at_120 = _random_drops(ball_actuator, 120)
    assert at_120 == 0 if ball_actuator == "orientation" else at_120 >= 10


def test_config_errors_name_the_field() -> None:
    with pytest.raises(ConfigError, match="whole multiple"):
        BatchSim("humanoid", 2, control_hz=35, sim_hz=600)
    with pytest.raises(ConfigError, match="num_envs"):
        BatchSim("humanoid", 0)
    sim = BatchSim("humanoid", 2, threads=1)
    with pytest.raises(ConfigError, match="targets must be"):
        sim.step(np.zeros((3, sim.num_dof)))
    with pytest.raises(ConfigError, match="env ids"):
        sim.reset([5])


def test_batch_sim_state_dict_continues_bit_for_bit():
    """A second simulator loaded with the first's state_dict steps to the same state (exact resume)."""
    a, b = BatchSim("humanoid", 3, 30, 600, 1), BatchSim("humanoid", 3, 30, 600, 1)
    g = torch.Generator().manual_seed(0)
    targets = 0.3 * torch.randn(4, 3, a.num_dof, generator=g)
    for k in range(2):
        a.step(targets[k])
    b.load_state_dict(a.state_dict())
    assert torch.equal(a.get_state().body_pos, b.get_state().body_pos)
    for k in range(2, 4):
        sa, sb = a.step(targets[k]).state, b.step(targets[k]).state
    assert torch.equal(sa.root_pos, sb.root_pos) and torch.equal(sa.dof_vel, sb.dof_vel)
    assert float(a.state_dict()["time"][0]) == pytest.approx(4 / 30)
    with pytest.raises(ConfigError, match="another model or number of environments"):
        BatchSim("humanoid", 2, 30, 600, 1).load_state_dict(a.state_dict())
