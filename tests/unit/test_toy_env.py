import math

import pytest
import torch

from ampkit.envs import get_env, list_envs
from ampkit.envs.toy_style import ToyStyleConfig, ToyStyleEnv, frame_features, reference_velocities
from ampkit.envs.vec_env import VecEnv
from ampkit.errors import ConfigError


def test_frame_features_by_hand():
    f = frame_features(torch.tensor([[0.0, 1.0], [2.0, 0.0]]), torch.tensor([[1.0, 0.0], [1.0, 1.0]]))
    assert torch.allclose(f, torch.tensor([[0.0, -1.0], [1.0, 1.0]]), atol=1e-6)


def test_reference_zigzags_at_ref_speed():
    cfg = ToyStyleConfig()
    v = reference_velocities(64, 20, cfg, torch.Generator().manual_seed(0))
    speed = v.norm(dim=-1)
    assert speed.mean().item() == pytest.approx(cfg.ref_speed, abs=0.02)
    turn = torch.atan2(frame_features(v[:, :-1], v[:, 1:])[..., 1], frame_features(v[:, :-1], v[:, 1:])[..., 0])
    # consecutive turns alternate in sign with magnitude ~ 2 * swing
    assert (turn[:, 1:] * turn[:, :-1] < 0).float().mean() > 0.99
    assert turn.abs().mean().item() == pytest.approx(2 * cfg.ref_swing, abs=0.05)


def test_registry_and_protocol():
    names = [e.name for e in list_envs()]
    assert "toy-style" in names
    env = get_env("toy-style").make(4, 0)
    assert isinstance(env, VecEnv)
    with pytest.raises(ConfigError, match="toy-styel"):
        get_env("toy-styel")


def test_progress_reward_by_hand():
    env = ToyStyleEnv(2, seed=0)
    env.reset()
    env.pos[:] = 0.0
    env.goal[:] = torch.tensor([3.0, 0.0])
    # full speed towards the goal: 2 m/s * 0.1 s = 0.2 m > cap 0.06 m -> reward 1; 0.15 * 2 m/s -> 0.03 m -> 0.5
    _, r, _, _ = env.step(torch.tensor([[1.0, 0.0], [0.15, 0.0]]))
    assert torch.allclose(r, torch.tensor([1.0, 0.5]), atol=1e-5)
    assert torch.allclose(env.pos, torch.tensor([[0.2, 0.0], [0.03, 0.0]]), atol=1e-6)


def test_history_refilled_from_reference_at_reset():
    env = ToyStyleEnv(256, seed=1)
    env.reset()
    w = env.history.window().reshape(256, 2, 2)
    # the newest frame is the frame of the reset velocities, and it lies on the reference's zig-zag
    assert torch.allclose(w[:, 0], frame_features(env.vel_prev, env.vel), atol=1e-5)
    assert w[:, 0, 0].abs().mean() < 0.2 and w[:, 0, 1].abs().mean() == pytest.approx(1.0, abs=0.1)
    assert (w[:, 0, 1] * w[:, 1, 1] < 0).all()  # the older frame turned the other way


def test_terminal_amp_obs_taken_before_reset():
    env = ToyStyleEnv(3, seed=2, cfg=ToyStyleConfig(max_episode_length=5))
    env.reset()
    env.steps[:] = torch.tensor([4, 0, 0])  # env 0 times out on this step
    act = torch.tensor([[0.5, 0.0]] * 3)
    obs, _, dones, extras = env.step(act)
    assert dones.tolist() == [True, False, False] and extras["time_outs"].tolist() == [True, False, False]
    # terminal window: newest frame is this step's move (1 m/s towards the old goal), seen from the old velocity
    assert extras["amp_obs"][0, 2:].tolist() != env.history.window()[0, 2:].tolist()
    newest = extras["amp_obs"][0, :2]
    assert newest.norm().item() == pytest.approx(1.0, abs=1e-5)
    # after reset the history is a reference window again, not the terminal frame
    assert torch.allclose(env.history.window()[0, :2], frame_features(env.vel_prev[0:1], env.vel[0:1])[0], atol=1e-5)
    assert not torch.allclose(env.history.window()[0, :2], newest)
    # the terminal observation is the pre-reset one; the returned obs is the new episode's
    assert not torch.allclose(extras["terminal_obs"][0], obs[0])
    assert torch.allclose(extras["terminal_obs"][1:], obs[1:])


def test_termination_when_far_from_goal():
    env = ToyStyleEnv(1, seed=0)
    env.reset()
    env.goal[:] = env.pos + torch.tensor([5.95, 0.0])
    _, _, dones, extras = env.step(torch.tensor([[-1.0, 0.0]]))
    assert dones.item() and not extras["time_outs"].item()


def test_goal_replaced_when_reached():
    env = ToyStyleEnv(1, seed=0)
    env.reset()
    env.goal[:] = env.pos + torch.tensor([0.3, 0.0])
    env.step(torch.tensor([[1.0, 0.0]]))
    d = (env.goal - env.pos).norm().item()
    assert 1.5 - 0.2 <= d <= 3.0 + 0.2


def test_seeded_env_is_reproducible_and_config_validated():
    a, b = ToyStyleEnv(8, seed=5), ToyStyleEnv(8, seed=5)
    assert torch.equal(a.reset(), b.reset())
    act = torch.full((8, 2), 0.3)
    assert torch.equal(a.step(act)[0], b.step(act)[0])
    with pytest.raises(ConfigError, match="history"):
        ToyStyleConfig(history=0)
    assert ToyStyleConfig().ref_swing == pytest.approx(math.pi / 4)
