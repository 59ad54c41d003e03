"""A heading run's scripted episode and its video: what ``ampkit render RUN --targets ...`` shows."""

import numpy as np
import pytest
import torch

from ampkit.cli import main
from ampkit.errors import ConfigError
from ampkit.rl.policy import ActorCritic
from ampkit.train.recipes import make_config
from ampkit.train.rollout import eval_env_for
from ampkit.train.task_episode import heading_episode, parse_targets


def _policy(cfg):
    env = eval_env_for(cfg, 1, 1.0, 0)
    torch.manual_seed(0)
    return ActorCritic.from_config(cfg.ppo, env.obs_dim, env.action_dim)


def test_the_goal_feature_is_the_goal_in_the_heading_frame():
    cfg = make_config("humanoid-heading", num_envs=2)
    env = eval_env_for(cfg, 2, 1.0, 0)
    env.reset()
    a = np.deg2rad([30.0, 200.0])
    direction = torch.tensor(np.stack([np.cos(a), np.sin(a)], axis=1), dtype=torch.float32)
    obs = env.set_heading_goal(direction, torch.tensor([0.7, 1.3]))
    h = env.heading(env.state).double().numpy()
    # the goal direction seen from the character: rotated by minus its heading
    local = np.stack([np.cos(a - h), np.sin(a - h)], axis=1)
    np.testing.assert_allclose(obs[:, -3:-1].double().numpy(), local, atol=1e-6)
    np.testing.assert_allclose(obs[:, -1].numpy(), [0.7, 1.3], atol=1e-7)
    imitate = eval_env_for(make_config("humanoid-imitate", num_envs=2), 2, 1.0, 0)
    imitate.reset()
    with pytest.raises(ConfigError, match="task.name='heading'"):
        imitate.set_heading_goal(direction, torch.ones(2))


def test_goals_change_at_their_times_and_the_episode_repeats():
    cfg = make_config("humanoid-heading", num_envs=4)
    goals = parse_targets("0:0:1.0,0.5:90:1.5")
    ep = heading_episode(_policy(cfg), cfg, 1.0, goals)
    assert ep.fps == 30.0 and ep.states.root_pos.shape == (31, 3) and ep.com_vel.shape == (31, 2)
    # the goal at 0.5 s drives step 15 onwards, i.e. frames 16 to 30
    np.testing.assert_allclose(ep.target_dir[:16], np.tile([1.0, 0.0], (16, 1)), atol=1e-7)
    np.testing.assert_allclose(ep.target_dir[16:], np.tile([0.0, 1.0], (15, 1)), atol=1e-7)
    np.testing.assert_allclose(ep.target_speed, [1.0] * 16 + [1.5] * 15)
    # the recorded velocity integrates to the centre of mass' displacement: the root moves with it roughly,
    # and exactly the velocity's own sum times dt is the COM path (frame 0 carries no step)
    assert np.all(ep.com_vel[0] == 0) and np.all(np.isfinite(ep.com_vel))
    assert (
        abs(ep.com_vel.sum(0) / ep.fps - (ep.states.root_pos[-1, :2] - ep.states.root_pos[0, :2]).numpy()).max() < 0.3
    )
    again = heading_episode(_policy(cfg), cfg, 1.0, goals)
    assert torch.equal(ep.states.root_pos, again.states.root_pos)  # deterministic, no random goal redraws
    with pytest.raises(ConfigError, match="lies past the episode"):
        heading_episode(_policy(cfg), cfg, 1.0, parse_targets("0:0:1,2:90:1"))
    walk = make_config("humanoid-imitate", num_envs=4)
    with pytest.raises(ConfigError, match="heading goals need a heading run"):
        heading_episode(_policy(walk), walk, 1.0, goals)


def test_render_targets_writes_the_video_with_arrow_and_plot(tmp_path, capsys):
    import av
    from PIL import Image

    from ampkit.train.trainer import Trainer

    run = tmp_path / "run"
    small = {"ppo.actor_hidden": (64, 64), "ppo.critic_hidden": (64,), "amp.hidden": (64,)}  # one quick iteration
    Trainer(make_config("humanoid-heading", steps=64, num_envs=2, **small), run).train(progress=False)
    out = tmp_path / "heading.mp4"
    args = ["render", str(run), "-o", str(out), "--seconds", "1", "--width", "160", "--height", "120"]
    assert main([*args, "--targets", "0:0:1,0.5:90:1", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "from 0.5 s, 90 deg at 1 m/s:" in text and "ratio" in text
    with av.open(str(out)) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    assert len(frames) == 31  # round(1 s * 30 Hz) + 1
    h, w, _ = frames[0].shape
    assert h == 120 and w > 160 and w % 2 == 0  # the plot panel stands beside the 160-pixel view
    with Image.open(out.with_suffix(".png")) as im:
        assert im.size[0] > 100
    # the arrow: green pixels in the view (the character is orange, the floor and sky grey-blue: none without it)
    view = frames[0][:, :160].astype(int)
    green = (view[..., 1] - view[..., 0] > 60) & (view[..., 1] - view[..., 2] > 60)
    assert green.sum() >= 10
    from ampkit.characters import get_character
    from ampkit.eval import render as rd

    ep = heading_episode(_policy(make_config("humanoid-heading", num_envs=2, **small)), make_config(
        "humanoid-heading", num_envs=2, **small), 0.1, parse_targets("0:0:1"))  # fmt: skip
    spec = get_character("humanoid")
    with rd.MotionRenderer(spec, rd.RenderConfig(width=160, height=120)) as r:
        q = rd.states_to_qpos(spec, r.model, ep.states)
        plain = next(iter(r.frames(q))).astype(int)
    assert ((plain[..., 1] - plain[..., 0] > 60) & (plain[..., 1] - plain[..., 2] > 60)).sum() == 0

    # the cursor moves right along the plot over the episode
    def cursor(f):
        p = f[:, 160:].astype(int)
        red = (p[..., 0] - p[..., 1] > 60) & (p[..., 0] - p[..., 2] > 60)
        return float(np.nonzero(red.any(0))[0].mean())

    assert cursor(frames[3]) < cursor(frames[15]) < cursor(frames[27])
    assert main([*args, "--targets", "0:0:1", "--style", "walk"]) == 2
    assert "choose one" in capsys.readouterr().err
    assert main([*args, "--targets", "3:0:1"]) == 2
    assert "must start at 0 s" in capsys.readouterr().err
