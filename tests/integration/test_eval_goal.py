"""``EvalConfig.goal``: a heading run evaluated with goals as in training, or with its clip's own heading and speed."""

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from ampkit.errors import ConfigError
from ampkit.eval.character_eval import EvalConfig
from ampkit.train.recipes import make_config
from ampkit.train.rollout import eval_env_for

TIMES = torch.tensor([0.0, 0.3, 0.6, 0.9], dtype=torch.float64)


def _run(goal):
    env = eval_env_for(make_config("humanoid-heading"), 4, 10.0, 0, goal)
    clips = torch.zeros(4, dtype=torch.long)
    env.reset_at(clips, TIMES)
    first = env.task.target_dir.clone(), env.task.target_speed.clone()
    changed = torch.zeros(4, dtype=torch.bool)
    for _ in range(300):  # 10 s of zero actions; the goals are what is looked at
        env.step(torch.zeros(4, env.action_dim))
        changed |= (env.task.target_dir != first[0]).any(-1)
    return env, clips, first, changed


def test_clip_goal_is_the_start_states_facing_and_speed_held_for_the_episode():
    env, clips, (direction, speed), changed = _run("clip")
    ref = env.lib.sample(clips, TIMES)
    # the facing, independently: the character's forward axis (x of its canonical frame: root rotation times the
    # heading offset, both w-first) in the world, projected on the floor
    q = ref.root_rot.double().numpy()
    off = np.asarray(env.spec.heading_offset)
    fwd = (Rotation.from_quat(q[:, [1, 2, 3, 0]]) * Rotation.from_quat(off[[1, 2, 3, 0]])).apply([1.0, 0.0, 0.0])
    yaw = np.arctan2(fwd[:, 1], fwd[:, 0])
    np.testing.assert_allclose(direction.double().numpy(), np.stack((np.cos(yaw), np.sin(yaw)), -1), atol=1e-5)
    want = np.clip(ref.root_lin_vel[:, :2].double().norm(dim=-1).numpy(), 0.5, 1.5)  # the task's speed range
    np.testing.assert_allclose(speed.double().numpy(), want, rtol=1e-5)
    assert not changed.any()  # one goal per episode


def test_task_goal_draws_directions_and_changes_them():
    env, clips, (direction, _), changed = _run("task")
    ref = env.lib.sample(clips, TIMES)
    facing = env.heading(ref)
    # uniform over the circle: the four draws are not all within 10 degrees of the start facing
    angle = torch.atan2(direction[:, 1], direction[:, 0])
    assert (torch.remainder(angle - facing + math.pi, 2 * math.pi) - math.pi).abs().max() > math.radians(10)
    assert changed.any()  # every 5 s on average (task.change_seconds): about 8 changes in 4 x 10 s


def test_an_unknown_goal_is_refused():
    with pytest.raises(ConfigError, match="eval goal 'straight': use one of"):
        EvalConfig(goal="straight")
