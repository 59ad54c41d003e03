"""The physics limit is measured on RSI walk states (walk-like contacts), not on the standing pose.

Asserts what the measurement simulates, never how fast it runs. Numbers measured once on walk
(humanoid3d_walk, 2026-12-16): mean ncon 1.56 on RSI states with tracking targets, 8.00 standing.
"""

import numpy as np
import pytest
import torch

from ampkit.motion.library import MotionLibrary
from ampkit.sim import BatchSim
from ampkit.sim.limit import compare_control_rates, rsi_control_rate, rsi_starts, standing_control_rate
from bench_modules import benchmark_module

WALK = ["humanoid3d_walk"]


@pytest.fixture(scope="module")
def sim_lib() -> tuple[BatchSim, MotionLibrary]:
    return BatchSim("humanoid", 4, threads=1, dtype=torch.float64), MotionLibrary(WALK)


def _bench_module():
    return benchmark_module("physics_limit")


def test_public_accessors_read_the_state_just_set_and_are_copies(sim_lib) -> None:
    sim, _ = sim_lib
    lib = MotionLibrary(WALK, dtype=torch.float64)
    g = torch.Generator().manual_seed(5)
    clips = lib.sample_clips(2, g)
    ref = lib.sample(clips, lib.sample_times(clips, g))
    sim.set_state(ref, [3, 1])
    s = {k: v.numpy() for k, v in ref.as_dict().items()}
    np.testing.assert_allclose(sim.qpos([3, 1]), sim.map.qpos(s["root_pos"], s["root_rot"], s["dof_pos"]), atol=1e-12)
    np.testing.assert_allclose(
        sim.qvel([3, 1]), sim.map.qvel(s["root_rot"], s["root_lin_vel"], s["root_ang_vel"], s["dof_vel"]), atol=1e-12
    )
    np.testing.assert_allclose(sim.ctrl([3, 1]), sim.map.ctrl(s["dof_pos"]), atol=1e-12)
    assert sim.qpos().shape == (4, sim.model.nq) and sim.qvel().shape == (4, sim.model.nv)
    assert sim.ctrl().shape == (4, sim.model.nu) and sim.qpos().dtype == np.float64
    q = sim.qpos([1])
    q[:] = 123.0  # a copy: the simulation is untouched
    assert not np.any(sim.qpos([1]) == 123.0)
    np.testing.assert_allclose(sim.get_state([1]).root_pos.numpy(), s["root_pos"][1:2], atol=1e-12)


def test_rsi_starts_are_reference_states_and_targets_track_the_reference(sim_lib) -> None:
    sim, lib = sim_lib
    st = rsi_starts(sim, lib, 9, segment_steps=5, seed=1)
    z = st.qpos[:, sim.map.root_qadr + 2]
    lo, hi = float(lib.root_pos[:, 2].min()), float(lib.root_pos[:, 2].max())
    assert np.all((z >= lo - 1e-5) & (z <= hi + 1e-5))
    assert np.abs(st.qvel).max() > 0.1  # reference velocities, not a start at rest
    assert st.ctrl.shape == (9, 5, sim.model.nu) and st.terminates.all()
    assert np.abs(np.diff(st.ctrl, axis=1)).max() > 1e-3  # the targets move with the reference
    held = rsi_starts(sim, lib, 9, segment_steps=5, seed=1, track=False)
    np.testing.assert_array_equal(held.qpos, st.qpos)  # same draws
    assert np.abs(np.diff(held.ctrl, axis=1)).max() == 0.0


def test_walk_rsi_states_have_walk_like_contacts_and_standing_has_eight(sim_lib) -> None:
    sim, lib = sim_lib
    rsi = rsi_control_rate(sim, lib, seconds=0.4, seed=2)
    standing = standing_control_rate(sim, seconds=0.2)
    assert rsi.states == "rsi" and standing.states == "standing"
    assert rsi.mean_ncon < 5.0, rsi.mean_ncon  # measured 1.56
    assert standing.mean_ncon >= 7.0, standing.mean_ncon  # measured 8.00
    assert rsi.segments >= 3 and rsi.control_steps >= 30 * (rsi.segments - 1)
    # Every segment started from an RSI state: root heights within the clip's range, unlike standing's.
    lo, hi = float(lib.root_pos[:, 2].min()), float(lib.root_pos[:, 2].max())
    h = rsi.start_root_height
    assert h.shape == (rsi.segments,) and np.all((h >= lo - 1e-5) & (h <= hi + 1e-5))
    assert np.unique(np.round(h, 6)).size > 1  # different phases
    np.testing.assert_allclose(standing.start_root_height, sim.default_qpos[sim.map.root_qadr + 2])
    assert rsi.control_steps_per_s > 0 and rsi.mj_steps_per_s == pytest.approx(20 * rsi.control_steps_per_s)


def test_compare_alternates_both_and_the_benchmark_takes_clip_names(sim_lib) -> None:
    sim, lib = sim_lib
    standing, rsi = compare_control_rates(sim, lib, seconds=0.2, chunk_seconds=0.05)
    assert standing.seconds >= 0.2 and rsi.seconds >= 0.2
    assert rsi.mean_ncon < standing.mean_ncon
    bench = _bench_module()
    assert bench.env_clips("humanoid-multistyle") == ("humanoid3d_walk", "humanoid3d_run", "humanoid3d_jump")
    lim = bench.physics_limit(WALK, "humanoid-imitate", seconds=0.15)
    assert lim.rsi.mean_ncon < 5.0 <= lim.standing.mean_ncon and lim.ratio > 0
    import dataclasses

    rsi = lim.rsi
    fast = dataclasses.replace(lim, rsi=dataclasses.replace(rsi, control_steps_per_s=3.0 * rsi.control_steps_per_s))
    both = bench.mean_limit([lim, fast])  # rates 1x and 3x: the mean 2x; the counts and seconds add up
    assert both.rsi.control_steps_per_s == pytest.approx(2.0 * lim.rsi.control_steps_per_s)
    assert both.rsi.control_steps == 2 * rsi.control_steps and both.rsi.seconds == pytest.approx(2 * rsi.seconds)
    assert both.standing.control_steps_per_s == pytest.approx(lim.standing.control_steps_per_s)
    assert "standing/RSI" in bench.limit_line("x", lim)


def test_a_multi_style_run_with_replaced_style_clips_is_measured_on_its_own_config() -> None:
    from ampkit.errors import ConfigError
    from ampkit.train.config import resolved
    from ampkit.train.recipes import make_config

    bench = _bench_module()
    cfg = make_config("humanoid-multistyle", **{"env_config.styles.walk.clips": ("humanoid3d_spin",)})
    own = resolved(cfg).env_config
    assert own.clips == ("humanoid3d_spin", "humanoid3d_run", "humanoid3d_jump")
    with pytest.raises(ConfigError, match="takes its clips from its styles"):  # the registry's styles, other clips
        bench.physics_limit(own.clips, "humanoid-multistyle", seconds=0.05)
    lim = bench.physics_limit(None, "humanoid-multistyle", seconds=0.05, config=own)
    assert lim.rsi.control_steps_per_s > 0 and lim.rsi.mean_ncon < lim.standing.mean_ncon


def test_the_limit_judges_falls_as_training_does_a_cartwheels_wrists_may_touch(sim_lib) -> None:
    # the timed loop allowed only the feet on the floor: a cartwheel's hand plants ended its segments as
    # falls where training goes on (CharacterEnv: every body the clip brings within ground_margin)
    sim, walk = sim_lib
    wheel = MotionLibrary(["humanoid3d_cartwheel"], dtype=torch.float64)
    wrists = [int(sim.map.body_ids[sim.skeleton.body_index(n)]) for n in ("left_wrist", "right_wrist")]
    feet = [int(sim.map.body_ids[sim.skeleton.body_index(n)]) for n in sim.spec.foot_bodies]
    for lib, hands in ((wheel, True), (walk, False)):
        ok = rsi_starts(sim, lib, 4, segment_steps=2, seed=0).ground_ok
        assert ok.shape == (4, sim.model.nbody) and ok[:, 0].all() and ok[:, feet].all()
        assert bool(ok[:, wrists].all()) is hands and int(ok.sum(axis=1).max()) == 1 + len(feet) + 2 * hands


def test_the_limit_takes_the_runs_own_ground_margin(monkeypatch) -> None:
    import dataclasses

    import ampkit.sim.limit as limit_mod
    from ampkit.envs import get_env

    seen: list[float] = []
    real = limit_mod.rsi_starts

    def spy(*args, **kwargs):  # the real starts; only the margin they were given is recorded
        seen.append(args[7] if len(args) > 7 else kwargs["ground_margin"])
        return real(*args, **kwargs)

    monkeypatch.setattr(limit_mod, "rsi_starts", spy)
    own = dataclasses.replace(get_env("humanoid-imitate").env_config, ground_margin=0.07)
    lim = _bench_module().physics_limit(None, "humanoid-imitate", seconds=0.05, config=own)
    assert seen == [0.07] and lim.rsi.control_steps > 0
