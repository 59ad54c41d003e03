"""A multi-style run's episode under a commanded style, with one switch: what ``ampkit render --style`` shows."""

import pytest
import torch

from ampkit.cli import main
from ampkit.errors import ConfigError
from ampkit.rl.policy import ActorCritic
from ampkit.train.recipes import make_config
from ampkit.train.rollout import eval_env_for, style_episode


def _policy(cfg):
    env = eval_env_for(cfg, 1, 1.0, 0)
    torch.manual_seed(0)
    return ActorCritic.from_config(cfg.ppo, env.obs_dim, env.action_dim)


def test_the_command_switches_at_the_asked_frame():
    cfg = make_config("humanoid-multistyle", num_envs=4)
    states, commanded, fps = style_episode(_policy(cfg), cfg, 1.0, "walk", switch_to="run", switch_at=0.5)
    assert fps == 30.0 and states.root_pos.shape == (31, 3)
    # frame 0 is the reset state; the command changes before step 15, so frames 16 onwards were made under run
    assert commanded == [0] * 16 + [1] * 15
    again, _, _ = style_episode(_policy(cfg), cfg, 1.0, "walk", switch_to="run", switch_at=0.5)
    assert torch.equal(states.root_pos, again.root_pos)  # deterministic
    alone, held, _ = style_episode(_policy(cfg), cfg, 1.0, "jump")
    assert held == [2] * 31


def test_bad_style_arguments_name_the_fix(tmp_path, capsys):
    cfg = make_config("humanoid-multistyle", num_envs=4)
    policy = _policy(cfg)
    with pytest.raises(ConfigError, match=r"--style 'dance': its styles are \['walk', 'run', 'jump'\]"):
        style_episode(policy, cfg, 1.0, "dance")
    with pytest.raises(ConfigError, match="--switch-at 2.0: must lie inside the episode"):
        style_episode(policy, cfg, 1.0, "walk", switch_to="run", switch_at=2.0)
    walk = make_config("humanoid-imitate", num_envs=4)
    with pytest.raises(ConfigError, match="is not a multi-style environment"):
        style_episode(_policy(walk), walk, 1.0, "walk")
    gaits = make_config("quadruped-gaits", num_envs=4)
    with pytest.raises(ConfigError, match="--style 'free' has no clips"):
        style_episode(_policy(gaits), gaits, 1.0, "free")
    assert main(["render", str(tmp_path), "-o", str(tmp_path / "x.mp4"), "--switch-to", "run"]) == 2
    assert "--switch-to needs --style" in capsys.readouterr().err
