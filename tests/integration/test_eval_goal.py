"""``EvalConfig.goal``: a heading run evaluated with goals as in training, or with its clip's own velocity."""

import math

import pytest
import torch

from ampkit.errors import ConfigError
from ampkit.eval.character_eval import EvalConfig
from ampkit.eval.episodes import clip_velocity, run_episodes
from ampkit.rl.policy import ActorCritic
from ampkit.train.recipes import make_config
from ampkit.train.rollout import eval_env_for, training_eval

TIMES = torch.tensor([0.0, 0.3, 0.6, 0.9], dtype=torch.float64)
#: humanoid3d_walk's root goes 1.23859 m along +x in its 1.266616 s loop (the clip file's last frame and length)
WALK_SPEED = 1.23859 / 1.266616


def _episodes(goal, steps=300):
    cfg = make_config("humanoid-heading")
    env = eval_env_for(cfg, 4, steps * 1 / 30, 0, goal)
    torch.manual_seed(0)
    policy = ActorCritic.from_config(cfg.ppo, env.obs_dim, env.action_dim)  # untrained: the goals are looked at
    return env, run_episodes(policy, env, torch.zeros(4, dtype=torch.long), TIMES, steps, goal)


def test_clip_velocity_is_the_loops_travel_over_its_length():
    env = eval_env_for(make_config("humanoid-heading"), 1, 1.0, 0)
    way, speed = clip_velocity(env.lib, torch.zeros(4, dtype=torch.long), TIMES)
    assert torch.allclose(speed, torch.full((4,), WALK_SPEED, dtype=torch.float64), rtol=1e-4)
    assert torch.allclose(way, torch.tensor([[1.0, 0.0]] * 4, dtype=torch.float64), atol=1e-6)


def test_clip_goal_asks_for_the_clips_speed_for_the_whole_episode():
    env, eps = _episodes("clip")
    for ep in eps:  # within the task's 0.5-1.5 m/s, so not clipped; no change in 10 s
        assert torch.allclose(ep.target_speed.double(), torch.full_like(ep.target_speed.double(), WALK_SPEED),
                              rtol=1e-5)  # fmt: skip
    assert torch.allclose(env.task.target_dir, torch.tensor([[1.0, 0.0]] * 4), atol=1e-6)


def test_task_goal_draws_speeds_and_changes_them():
    env, eps = _episodes("task")
    first = torch.stack([ep.target_speed[0] for ep in eps])
    assert not torch.allclose(first, torch.full_like(first, WALK_SPEED), atol=0.05)  # uniform in 0.5-1.5
    changed = [bool((ep.target_speed != ep.target_speed[0]).any()) for ep in eps]
    assert any(changed)  # every 5 s on average (task.change_seconds): about 8 changes in 4 x 10 s
    angle = torch.atan2(env.task.target_dir[:, 1], env.task.target_dir[:, 0])
    assert angle.abs().max() > math.radians(10)  # directions drawn over the circle, not the clip's +x


def test_clip_goal_in_an_environment_whose_goals_change_is_refused():
    cfg = make_config("humanoid-heading")
    env = eval_env_for(cfg, 4, 10.0, 0)  # the training goals: they change every 5 s on average
    policy = ActorCritic.from_config(cfg.ppo, env.obs_dim, env.action_dim)
    with pytest.raises(ConfigError, match=r"goals change \(task.change_seconds=5\); build it with eval_env_for"):
        run_episodes(policy, env, torch.zeros(4, dtype=torch.long), TIMES, 30, "clip")


def test_an_unknown_goal_is_refused():
    with pytest.raises(ConfigError, match="eval goal 'straight': use one of"):
        EvalConfig(goal="straight")


@pytest.mark.parametrize("goal", ["clip", "task"])
def test_the_trainers_periodic_evaluation_asks_for_the_goal_its_config_names(goal):
    cfg = make_config("humanoid-heading", eval_goal=goal, **{"env_config.max_episode_seconds": 2.0})
    env = eval_env_for(cfg, 4, 2.0, 0, goal)
    torch.manual_seed(0)
    policy = ActorCritic.from_config(cfg.ppo, env.obs_dim, env.action_dim)
    stats, env = training_eval(policy, cfg, None)  # two phases and two random starts of the one walk clip
    assert 0.0 <= stats["eval/fall_rate"] <= 1.0
    speed, way = env.task.target_speed.double(), env.task.target_dir
    if goal == "clip":  # the last goal of each episode is still the clip's 0.978 m/s along +x
        assert torch.allclose(speed, torch.full((4,), WALK_SPEED, dtype=torch.float64), rtol=1e-5)
        assert torch.allclose(way, torch.tensor([[1.0, 0.0]] * 4), atol=1e-6)
    else:  # drawn uniformly in 0.5-1.5 m/s over the circle
        assert not torch.allclose(speed, torch.full((4,), WALK_SPEED, dtype=torch.float64), atol=0.05)
        assert torch.atan2(way[:, 1], way[:, 0]).abs().max() > math.radians(10)


def test_an_unknown_training_eval_goal_is_refused():
    with pytest.raises(ConfigError, match=r"eval_goal.*must be one of \('task', 'clip'\)"):
        make_config("humanoid-heading", eval_goal="straight")


def test_each_periodic_evaluation_draws_alike_so_a_resumed_run_logs_what_an_uninterrupted_one_did():
    # quadruped-robust redraws friction, masses and gains at every reset and pushes: from generators that
    # carried on between evaluations, the second evaluation on a reused env differed from one on a new env
    cfg = make_config("quadruped-robust", **{"env_config.max_episode_seconds": 1.0})
    env = eval_env_for(cfg, 1, 1.0, 0)
    torch.manual_seed(0)
    policy = ActorCritic.from_config(cfg.ppo, env.obs_dim, env.action_dim)
    first, env = training_eval(policy, cfg, None)
    again, _ = training_eval(policy, cfg, env)
    fresh, _ = training_eval(policy, cfg, None)
    assert first == again == fresh and first["eval/pose_error_dtw"] > 0
