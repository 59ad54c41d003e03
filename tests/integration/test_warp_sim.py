"""The MuJoCo Warp backend against the CPU backend (BatchSim): same model, same states, same targets.

Runs on a CUDA device where Warp sees one, else on Warp's CPU device (slow, but the same kernels);
skipped where mujoco-warp is not installed (``pip install 'ampkit[warp]'``). The first run compiles
Warp's kernels (about a minute on 2 cores; cached in ``~/.cache/warp`` afterwards).

Both backends get ``position3`` ball servos (MuJoCo Warp has no ``orientation`` actuator). The CPU
backend runs in float64, MuJoCo Warp in float32, so the two agree closely, not bit for bit.
"""

import numpy as np
import pytest
import torch

from ampkit.characters.mjcf import MJCFConfig
from ampkit.errors import ConfigError
from ampkit.motion.library import MotionLibrary
from ampkit.sim import BatchSim

wp = pytest.importorskip("warp", reason="MuJoCo Warp backend: pip install 'ampkit[warp]'")
pytest.importorskip("mujoco_warp", reason="MuJoCo Warp backend: pip install 'ampkit[warp]'")

from test_tracking import CLIPS, _track  # noqa: E402  (same directory)

from ampkit.sim.warp_sim import WarpSim  # noqa: E402

DEVICE = "cuda" if wp.get_cuda_device_count() > 0 else "cpu"
P3 = MJCFConfig(ball_actuator="position3")


def _pair(n: int) -> tuple[BatchSim, WarpSim]:
    cpu = BatchSim("humanoid", n, 30, 600, threads=1, mjcf=P3, dtype=torch.float64)
    return cpu, WarpSim("humanoid", n, 30, 600, device=DEVICE, dtype=torch.float64)


def test_states_after_stepping_towards_the_clip_match_the_cpu_backend():
    """From 4 walk states, 15 control steps (0.5 s, 300 physics steps) towards the clip's next poses."""
    lib = MotionLibrary(["humanoid3d_walk"], dtype=torch.float64)
    cpu, gpu = _pair(4)
    clips = torch.zeros(4, dtype=torch.int64)
    t = torch.tensor([0.0, 0.3, 0.6, 0.9], dtype=torch.float64)
    start = lib.sample(clips, t)
    cpu.set_state(start)
    gpu.set_state(start)
    s0 = gpu.get_state()
    torch.testing.assert_close(s0.body_pos.cpu(), cpu.get_state().body_pos, atol=1e-6, rtol=0)  # FK only
    assert torch.equal(gpu.body_contact().cpu(), cpu.body_contact())
    worst, contact_agree = 0.0, []
    for _ in range(15):
        t = t + cpu.control_dt
        target = lib.sample(clips, t).dof_pos
        a, b = cpu.step(target), gpu.step(target)
        assert not bool(a.failed.any()) and not bool(b.failed.cpu().any())
        worst = max(worst, float((a.state.body_pos - b.state.body_pos.cpu()).norm(dim=-1).max()))
        contact_agree.append(float((a.body_contact == b.body_contact.cpu()).float().mean()))
    print(f"\nWarp ({DEVICE}) vs CPU over 0.5 s: worst body position gap {worst * 1000:.3f} mm, contacts agree "
          f"{np.mean(contact_agree):.3f}")  # fmt: skip
    # Measured on Warp's CPU device (2026-12-20): 0.004 mm, every contact the same
    assert worst < 5e-5  # 0.05 mm after 300 physics steps with foot contacts, float32 against float64
    assert np.mean(contact_agree) >= 0.99


def test_tracking_of_walk_run_and_spinkick_matches_the_cpu_numbers():
    """The root driven from the clip, PD servos tracking it: mean body error per clip within 1% of the CPU's.

    Measured on Warp's CPU device (2026-12-20): walk 3.50 / 3.50 cm, run 8.05 / 8.05, spinkick 9.02 / 9.02.
    """
    lib = MotionLibrary(CLIPS, dtype=torch.float64)
    cpu, gpu = _pair(len(CLIPS))
    e_cpu = _track(cpu, lib, 1.0).mean(axis=0)
    e_gpu = _track(gpu, lib, 1.0).mean(axis=0)
    pairs = zip(CLIPS, e_cpu, e_gpu, strict=True)
    print("\ntracking error over 1 s (cm), CPU / Warp: " + ", ".join(
        f"{c.removeprefix('humanoid3d_')} {100 * x:.2f} / {100 * y:.2f}" for c, x, y in pairs))  # fmt: skip
    assert np.all(e_cpu > 0.005)  # the servos lag the clip: a real error to compare
    np.testing.assert_allclose(e_gpu, e_cpu, rtol=0.01)


def test_exact_resume_from_state_dict():
    lib = MotionLibrary(["humanoid3d_walk"], dtype=torch.float64)
    _, sim = _pair(2)
    sim.set_state(lib.sample(torch.zeros(2, dtype=torch.int64), torch.tensor([0.1, 0.5], dtype=torch.float64)))
    target = sim.get_state().dof_pos
    sim.step(target)
    saved = sim.state_dict()
    want = [sim.step(target).state.body_pos.cpu() for _ in range(3)]
    sim.reset()
    sim.load_state_dict(saved)
    got = [sim.step(target).state.body_pos.cpu() for _ in range(3)]
    for w, g in zip(want, got, strict=True):
        assert torch.equal(w, g)


def test_blow_ups_reset_only_those_environments_and_errors_name_the_fix():
    _, sim = _pair(3)
    target = torch.zeros(3, sim.num_dof, dtype=torch.float64)
    target[1, 0] = float("nan")
    out = sim.step(target)
    assert out.failed.cpu().tolist() == [False, True, False]
    with pytest.raises(ConfigError, match="position3"):
        WarpSim("humanoid", 2, device=DEVICE, mjcf=MJCFConfig(ball_actuator="orientation"))
    with pytest.raises(ConfigError, match="device='tpu:0'"):
        WarpSim("humanoid", 2, device="tpu:0")
    with pytest.raises(ConfigError, match="targets must be"):
        sim.step(torch.zeros(2, sim.num_dof))


def test_a_character_env_runs_on_warp_and_resumes_exactly():
    """``physics="warp:DEVICE"``: the same observations layout as the CPU env, results on the CPU, exact resume."""
    from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
    from ampkit.envs.tasks import TaskConfig

    cfg = CharacterEnvConfig(physics=f"warp:{DEVICE}", task=TaskConfig(name="heading"))
    env, ref = CharacterEnv(4, 0, cfg), CharacterEnv(4, 0, CharacterEnvConfig(threads=1, task=TaskConfig("heading")))
    obs = env.reset()
    assert obs.shape == ref.reset().shape and obs.device.type == "cpu"
    actions = torch.zeros(4, env.action_dim)
    for _ in range(3):
        obs, r, done, x = env.step(actions)
    assert bool(torch.isfinite(obs).all()) and x["amp_obs"].shape == (4, env.amp_obs_dim)
    assert float(x["task/speed_along"].abs()) < 5.0 and bool(torch.isfinite(r).all())
    saved = env.state_dict()
    want = [env.step(actions)[0] for _ in range(3)]
    env.load_state_dict(saved)
    got = [env.step(actions)[0] for _ in range(3)]
    for w, g in zip(want, got, strict=True):
        assert torch.equal(w, g)
    with pytest.raises(ConfigError, match="physics='bullet'"):
        CharacterEnvConfig(physics="bullet")
    from ampkit.envs.safety import SafetyRewardConfig

    with pytest.raises(ConfigError, match="safety to None"):
        CharacterEnvConfig(physics="warp", safety=SafetyRewardConfig())
