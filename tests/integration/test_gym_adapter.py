"""``to_gymnasium``: gymnasium's own checks (spaces, obs in space, single-env checker) and random steps."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import (
    _check_box_action_space,
    _check_box_observation_space,
    check_obs,
    check_space,
)

from ampkit.envs import make_env, to_gymnasium


class _One(gym.Env):
    """A one-environment view of the adapter, so gymnasium's single-env checker can run over it."""

    def __init__(self, venv):
        self.venv = venv
        self.observation_space = venv.single_observation_space
        self.action_space = venv.single_action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, info = self.venv.reset(seed=seed)
        return obs[0], {}

    def step(self, action):
        obs, r, term, trunc, _ = self.venv.step(action[None])
        return obs[0], float(r[0]), bool(term[0]), bool(trunc[0]), {}


@pytest.mark.parametrize("name", ["humanoid-imitate", "toy-style"])
def test_gymnasium_checks_and_random_steps(name):
    kw = {"threads": 1} if name.startswith("humanoid") else {}
    venv = to_gymnasium(make_env(name, 4, 0, **kw))
    assert isinstance(venv, gym.vector.VectorEnv)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    check_space(venv.single_observation_space, "observation", _check_box_observation_space)
    check_space(venv.single_action_space, "action", _check_box_action_space)
    obs, _ = venv.reset(seed=5)
    check_obs(obs, venv.observation_space, "reset")
    obs2, _ = venv.reset(seed=5)
    np.testing.assert_array_equal(obs, obs2)  # seeded resets are reproducible
    venv.action_space.seed(0)
    finals = 0
    for _ in range(300 if name.startswith("humanoid") else 200):
        obs, r, term, trunc, info = venv.step(venv.action_space.sample())
        check_obs(obs, venv.observation_space, "step")
        assert r.shape == (4,) and term.dtype == bool and trunc.dtype == bool
        assert info["amp_obs"].shape == (4, venv.amp_obs_dim) and np.isfinite(info["amp_obs"]).all()
        if "final_obs" in info:
            np.testing.assert_array_equal(info["_final_info"], info["_final_obs"])  # gymnasium's SAME_STEP keys
            finals += int(info["_final_obs"].sum())
    assert finals > 0  # episodes ended and were reset in the same step
    assert venv.sample_reference_amp_obs(5).shape == (5, venv.amp_obs_dim)
    # the action box is the range the environment acts in: a character's action_clip (3), the toy's 1
    assert float(venv.single_action_space.high[0]) == (3.0 if name.startswith("humanoid") else 1.0)


def test_a_fall_is_terminated_with_its_last_observation_and_a_time_out_truncated():
    # toy-style: observation[0] is the distance to the goal; an episode ends (terminated) beyond 6 m of it
    venv = to_gymnasium(make_env("toy-style", 4, 0))
    obs, _ = venv.reset(seed=1)
    seen = False
    for _ in range(200):
        away = -np.eye(2, dtype=np.float32)[None, 0].repeat(4, 0)  # straight away from the goal (its frame)
        obs, _, term, trunc, info = venv.step(away)  # (the reset staggers the clocks: time-outs come too)
        assert not (term & trunc).any()
        if term.any():
            seen = True
            assert (info["final_obs"][term, 0] > 6.0).all()  # the last observation, beyond the limit
            assert (obs[term, 0] < 6.0).all()  # the returned one: the next episode's first
    assert seen
    short = to_gymnasium(make_env("toy-style", 4, 0, max_episode_length=2))
    short.reset(seed=1)  # clocks staggered over the 2 steps: each env times out in the first or the second
    _, _, term1, trunc1, _ = short.step(np.zeros((4, 2), np.float32))
    _, _, term2, trunc2, _ = short.step(np.zeros((4, 2), np.float32))
    assert (trunc1 | trunc2).all() and not (term1 | term2).any()  # a time-out is a truncation, not a termination


def test_single_env_view_passes_gymnasium_check_env():
    check_env(_One(to_gymnasium(make_env("humanoid-imitate", 1, 0, threads=1))), skip_render_check=True)


def test_a_multi_style_env_gives_its_style_ids_and_per_style_references():
    env = make_env("toy-multistyle", 8, 0)
    venv = to_gymnasium(env)
    obs, _ = venv.reset(seed=3)
    assert venv.num_styles == env.num_styles == 2 and venv.has_data == tuple(env.has_data)
    for _ in range(20):
        command = obs[:, -venv.num_styles :].argmax(-1)  # the one-hot the policy acted under
        obs, _, term, trunc, info = venv.step(np.zeros((8, env.action_dim), np.float32))
        assert info["style_ids"].dtype == np.int64 and (info["style_ids"] == command).all()
        if (term | trunc).any():
            assert (info["final_info"]["style_ids"] == info["style_ids"]).all()
    refs = venv.sample_reference_amp_obs_styles(5)
    assert sorted(refs) == [s for s, d in enumerate(env.has_data) if d]
    assert all(r.shape == (5, venv.amp_obs_dim) and r.dtype == np.float32 for r in refs.values())
    one = to_gymnasium(make_env("toy-style", 2, 0))
    single = one.sample_reference_amp_obs_styles(3)
    assert list(single) == [0] and single[0].shape == (3, one.amp_obs_dim) and one.num_styles == 1
