"""Domain randomisation inside CharacterEnv: redrawn at reset, delays actions, pushes, survives resume."""

import numpy as np
import torch

from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
from ampkit.envs.randomization import DomainRandomizationConfig, Range


def env_with(n=8, seed=0, **rand):
    return CharacterEnv(n, seed, CharacterEnvConfig(threads=1, randomization=DomainRandomizationConfig(**rand)))


def test_parameters_are_drawn_per_env_and_redrawn_at_reset():
    env = env_with(8, friction=Range(0.3, 1.2), mass_scale=Range(0.8, 1.2))
    env.reset()
    fr = env.sim.batch.expanded("geom_friction")[:, 0, 0].copy()
    np.testing.assert_allclose(fr, env.rand.friction.numpy(), rtol=1e-6)
    assert fr.min() >= 0.3 and fr.max() <= 1.2 and np.ptp(fr) > 0.05
    ids = torch.tensor([2, 5])
    env._reset_ids(ids)
    fr2 = env.sim.batch.expanded("geom_friction")[:, 0, 0]
    keep = np.setdiff1d(np.arange(8), ids.numpy())
    np.testing.assert_array_equal(fr2[keep], fr[keep])
    assert not np.allclose(fr2[ids.numpy()], fr[ids.numpy()])


def test_reseed_draws_every_envs_parameters_as_a_freshly_built_env_does():
    rand = {"friction": Range(0.3, 1.2), "mass_scale": Range(0.8, 1.2)}
    env, fresh = env_with(8, 5, **rand), env_with(8, 5, **rand)
    built = env.sim.batch.expanded("geom_friction")[:, 0, 0].copy()
    env._reset_ids(torch.tensor([3]))  # an evaluation's fall resets env 3: its parameters are redrawn
    assert env.sim.batch.expanded("geom_friction")[3, 0, 0] != built[3]
    env.reseed(5)
    np.testing.assert_array_equal(env.sim.batch.expanded("geom_friction")[:, 0, 0], built)
    torch.testing.assert_close(env.rand.mass_scale, fresh.rand.mass_scale, rtol=0, atol=0)
    np.testing.assert_array_equal(env.sim.batch.expanded("body_mass"), fresh.sim.batch.expanded("body_mass"))


def test_action_delay_holds_back_the_targets():
    delayed = env_with(2, seed=3, action_delay=(2, 2))
    plain = CharacterEnv(2, 3, CharacterEnvConfig(threads=1))
    for e in (delayed, plain):
        e.reset_at(torch.zeros(2, dtype=torch.long), torch.full((2,), 0.2))
    kick = torch.full((2, delayed.action_dim), 0.5)
    zero = torch.zeros_like(kick)
    delayed.step(kick)
    plain.step(zero)
    # One step in, the delayed env has applied the zero (offset-only) action, like the plain env did.
    np.testing.assert_allclose(delayed.sim.ctrl(), plain.sim.ctrl(), atol=1e-6)
    delayed.step(zero)
    delayed.step(zero)  # the kick reaches the actuators on the third step
    target = (delayed.action_offset + 0.5).numpy()[None].repeat(2, 0)
    np.testing.assert_allclose(delayed.sim.ctrl(), delayed.sim.map.ctrl(target), atol=1e-6)


def test_pushes_change_the_root_velocity_on_schedule():
    env = env_with(64, seed=1, push_interval_s=0.1, push_velocity=Range(1.0, 1.0))
    env.reset_at(torch.zeros(64, dtype=torch.long), torch.full((64,), 0.2))
    ref = CharacterEnv(64, 1, CharacterEnvConfig(threads=1))
    ref.reset_at(torch.zeros(64, dtype=torch.long), torch.full((64,), 0.2))
    a = torch.zeros(64, env.action_dim)
    for _ in range(3):  # 0.1 s = 3 control steps: every env is pushed once
        env.step(a)
        ref.step(a)
    dv = (env.state.root_lin_vel[:, :2] - ref.state.root_lin_vel[:, :2]).norm(dim=-1)
    assert (dv > 0.3).float().mean() > 0.9


def test_randomised_env_state_round_trips():
    env = env_with(4, seed=2, friction=Range(0.3, 1.2), action_delay=(0, 2), obs_noise_std=0.01)
    env.reset()
    a = torch.zeros(4, env.action_dim)
    env.step(a)
    saved = env.state_dict()
    obs1 = [env.step(a)[0] for _ in range(3)]
    other = env_with(4, seed=99, friction=Range(0.3, 1.2), action_delay=(0, 2), obs_noise_std=0.01)
    other.load_state_dict(saved)
    obs2 = [other.step(a)[0] for _ in range(3)]
    for x, y in zip(obs1, obs2, strict=True):
        assert torch.equal(x, y)
