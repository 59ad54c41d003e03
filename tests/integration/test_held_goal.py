"""Held heading goals on quadruped-gaits' data-free style: the goal holds straight ahead of each start, the
command stays forced, and the speed ratio agrees with the centre of mass's displacement."""

import pytest
import torch

from ampkit.eval.held_goal import held_goal_speeds
from ampkit.train.recipes import make_config
from ampkit.train.rollout import eval_env_for

FREE = 2  # quadruped-gaits: pace, trot, free


class StandingRecorder:
    """Zero actions (the PD targets' default pose); records what the environment holds before each step."""

    def __init__(self, env):
        self.env, self.com, self.dirs, self.speeds, self.commands, self.facing = env, [], [], [], [], None
        self.deterministic = []

    def act(self, obs, deterministic=True):
        env = self.env
        self.deterministic.append(deterministic)
        if self.facing is None:
            self.facing = env.heading(env.state).double()
            self.starts = (env.clip_ids.clone(), env.start_time.clone())
        self.com.append(env.com()[:, :2].double().clone())
        self.dirs.append(env.task.target_dir.clone())
        self.speeds.append(env.task.target_speed.clone())
        self.commands.append(obs[:, -env.num_styles :].argmax(-1))
        return torch.zeros(obs.shape[0], env.action_dim), None, None


def test_free_style_held_goals_hold_and_their_ratio_is_the_displacement_over_the_target():
    env = eval_env_for(make_config("quadruped-gaits"), 6, 3.0, 0, goal="clip")
    rec = StandingRecorder(env)
    out = held_goal_speeds(rec, env, FREE, (0.4, 0.8), seconds=2.0, settle_seconds=1.0)
    steps, settle = 60, 30  # 2 s and 1 s at 30 Hz
    assert len(rec.com) == steps
    clips, times = rec.starts  # the clips in turn, each at phases 0, 1/3 and 2/3 of its duration
    assert clips.tolist() == [0, 1] * 3
    torch.testing.assert_close(times, env.lib.clip_duration[clips].double() * torch.tensor([0, 0, 1, 1, 2, 2]) / 3)
    start_way = torch.stack((torch.cos(rec.facing), torch.sin(rec.facing)), dim=-1)
    torch.testing.assert_close(rec.dirs[0].double(), start_way, atol=1e-6, rtol=0)  # straight ahead of each start
    assert all(torch.equal(d, rec.dirs[0]) for d in rec.dirs)  # held: no goal changes in the episode
    # speeds by phase, so that each starts from both clips: (pace, 0.4) (trot, 0.4) (pace, 0.8) (trot, 0.8) ...
    speeds = torch.tensor([0.4, 0.4, 0.8, 0.8, 0.4, 0.4])
    assert all(torch.equal(s, speeds) for s in rec.speeds)
    assert all(bool((c == FREE).all()) for c in rec.commands)  # forced for every step, never switched
    assert env.command.forced is None  # and left free afterwards
    # independent of com_vel: mean speed along the goal from the centre of mass's displacement after 1 s
    com = torch.cat((torch.stack(rec.com), env.com()[None, :, :2].double()))
    along = ((com[-1] - com[settle]) * start_way).sum(-1) / ((steps - settle) * env.dt)
    ratio = along / speeds.double()
    assert out["held_speeds"] == [0.4, 0.8]
    assert out["held_speed_ratio_by_speed"][0] == pytest.approx(float(ratio[[0, 1, 4, 5]].mean()), abs=2e-3)
    assert out["held_speed_ratio_by_speed"][1] == pytest.approx(float(ratio[[2, 3]].mean()), abs=2e-3)
    assert out["held_speed_ratio"] == pytest.approx(float(ratio.mean()), abs=2e-3)


def test_a_style_with_clips_starts_its_held_goals_on_its_own_clips():
    env = eval_env_for(make_config("quadruped-gaits"), 6, 3.0, 0, goal="clip")
    trot = env.style_names.index("trot")
    own = torch.nonzero(env.style_weights[trot] > 0).squeeze(-1).tolist()
    assert len(own) == 1 and env.lib.num_clips == 2  # trot starts on its one clip in training
    rec = StandingRecorder(env)
    held_goal_speeds(rec, env, trot, (0.4, 0.8), seconds=0.2, settle_seconds=0.1, deterministic=False)
    assert rec.deterministic == [False] * 6  # sampled actions where asked (benchmarks/held_pace.py)
    clips, times = rec.starts
    assert clips.tolist() == own * 6  # not the pace clip, which a trot episode never starts on
    torch.testing.assert_close(times, env.lib.clip_duration[clips].double() * torch.arange(6).double() / 6)
    torch.testing.assert_close(rec.speeds[0], torch.tensor([0.4, 0.8, 0.4, 0.8, 0.4, 0.8]).to(rec.speeds[0].dtype))
