"""Multi-style resets: a start redrawn onto the commanded style's clip follows adaptive starts; a shared-speed
curriculum is refused where the styles draw their own speeds."""

import pytest
import torch

from ampkit.envs import make_env
from ampkit.envs.adaptive_starts import AdaptiveStartConfig
from ampkit.envs.randomization import Range
from ampkit.errors import ConfigError


def test_every_start_follows_the_adaptive_draw_where_the_clip_was_redrawn_for_the_style():
    # by fall rate alone (uniform 0, no look-back), every bin but one per clip without falls: every RSI start
    # must lie in that bin, also where the parent's clip belonged to another style and was drawn again
    cfg = AdaptiveStartConfig(bin_seconds=0.25, uniform=0.0, lookback_bins=0)
    env = make_env("humanoid-multistyle", 48, 0, threads=1, adaptive_starts=cfg, rsi_prob=1.0)
    starts = env.starts
    starts.rates.zero_()
    starts.rates[:, 1] = 1.0  # [0.25, 0.5) s of each clip
    env.reset()
    own = env.style_weights[env.command.ids, env.clip_ids] > 0
    assert bool(own.all())  # each env starts on a clip of its commanded style
    t = env.start_time.double()
    assert bool(((t >= 0.25) & (t < 0.5)).all()), t[(t < 0.25) | (t >= 0.5)]


def test_a_curriculum_on_the_shared_speed_range_is_refused_where_styles_set_their_speeds():
    env = make_env("humanoid-multistyle", 2, 0, threads=1)
    with pytest.raises(ConfigError, match="styles draw their own target speeds"):
        env.set_curriculum_range("task.speed_range", Range(0.0, 1.0))
    env.set_curriculum_range("task.goal_angle", Range(-1.0, 1.0))  # the goal angle is shared: allowed
    assert env.task.cfg.goal_angle == (-1.0, 1.0)
    assert torch.isfinite(env.task.target_speed).all()


def test_evaluations_start_uniformly_though_the_run_trained_with_adaptive_starts():
    # the benchmark's RSI watch and fall_causes took the run's env config, sampler included: it learnt from
    # the evaluation's own falls and put the humanoid jump's starts at 0.75 s (59 falls in 64 env-minutes
    # where uniform starts fell 11 times)
    from ampkit.train.builders import make_eval_env, make_train_env
    from ampkit.train.recipes import make_config

    cfg = make_config("humanoid-multistyle", num_envs=4, **{"env_config.adaptive_starts": AdaptiveStartConfig()})
    assert make_train_env(cfg).starts is not None  # training keeps its sampler
    ev = make_eval_env(cfg, 64, 0)
    assert ev.starts is None and ev.cfg.rsi_prob == cfg.env_config.rsi_prob
    ev.reset()
    t = ev.start_time[ev.start_time > 0].double() / ev.lib.clip_duration[ev.clip_ids[ev.start_time > 0]]
    assert t.numel() > 30 and 0.3 < float(t.mean()) < 0.7  # uniform phases over the clips


def _jump_styles(angle):
    """humanoid-multistyle's styles with the jump's new goals drawn within ``angle`` rad of the facing."""
    import dataclasses

    from ampkit.envs.registry import env_config_with

    base = env_config_with("humanoid-multistyle")
    return tuple(dataclasses.replace(s, goal_angle=angle) if s.name == "jump" else s for s in base.styles)


def test_a_styles_goal_angle_holds_for_its_commanded_envs_only_and_refuses_the_shared_curriculum():
    env = make_env("humanoid-multistyle", 96, 0, threads=1, styles=_jump_styles((-0.4, 0.4)))
    env.reset()
    jump = env.style_names.index("jump")
    assert torch.isnan(env.style_angles[0]).all()  # walk: the task's goal_angle (None: over the circle)
    torch.testing.assert_close(env.style_angles[jump], torch.tensor([-0.4, 0.4]))
    cmd = env.command.ids
    assert 20 < int((cmd == jump).sum()) < 50  # a third of 96
    assert torch.equal(
        env.task.angle_bounds[cmd == jump], torch.tensor([-0.4, 0.4]).repeat(int((cmd == jump).sum()), 1)
    )
    assert not env.task.angle_ranged[cmd != jump].any() and env.task.angle_ranged[cmd == jump].all()
    # every environment's next goal: jump-commanded ones within 0.4 rad of their facing, the others anywhere
    facing = torch.linspace(-3.0, 3.0, 96)
    env.task.reset(torch.arange(96), torch.zeros(96, 2), facing)
    rel = torch.atan2(env.task.target_dir[:, 1], env.task.target_dir[:, 0]) - facing
    rel = torch.atan2(torch.sin(rel), torch.cos(rel)).abs()
    assert float(rel[cmd == jump].max()) <= 0.4 + 1e-5
    assert float(rel[cmd != jump].max()) > 1.5  # 60 draws over the circle: P(all within 1.5 rad) = 0.48^60
    with pytest.raises(ConfigError, match="styles draw their own goal angles"):
        env.set_curriculum_range("task.goal_angle", Range(-1.0, 1.0))
    with pytest.raises(ConfigError, match=r"style 'jump': goal_angle=\(0.5, -0.5\): need -pi <= low <= high"):
        _jump_styles((0.5, -0.5))


def test_a_switch_into_a_style_with_goal_angles_redraws_the_heading_and_the_state_checkpoints():
    # a switch into jump kept the walk's heading (up to 180 degrees off) until the next goal change; and the
    # goal state held nan for the styles without a range, which every checkpoint refused
    from ampkit.envs.tasks import to_heading_frame
    from ampkit.train.health import require_finite_state

    env = make_env("humanoid-multistyle", 64, 0, threads=1, styles=_jump_styles((-0.3, 0.3)))
    env.force_style(0)  # walk
    env.reset()
    obs = env.step(torch.zeros(64, env.action_dim))[0]
    facing = env.heading(env.state)
    env.task.reset(torch.arange(64), env.state.root_pos[:, :2], facing)  # later walk goals: over the circle
    before = env.task.target_dir.clone()
    rel = lambda d: torch.atan2(torch.sin(torch.atan2(d[:, 1], d[:, 0]) - facing),  # noqa: E731
                                torch.cos(torch.atan2(d[:, 1], d[:, 0]) - facing)).abs()  # fmt: skip
    assert float(rel(before).max()) > 1.0  # walk goals over the circle: some far off the facing
    obs = env.switch_style(env.style_names.index("jump"), obs)
    assert float(rel(env.task.target_dir).max()) <= 0.3 + 1e-5
    torch.testing.assert_close(obs[:, env.frame_dim : env.frame_dim + 2], to_heading_frame(env.task.target_dir, facing))
    require_finite_state({"env": env.state_dict()}, "checkpoint.pt")
    again = make_env("humanoid-multistyle", 64, 0, threads=1, styles=_jump_styles((-0.3, 0.3)))
    again.load_state_dict(env.state_dict())
    assert torch.equal(again.task.angle_ranged, env.task.angle_ranged) and bool(env.task.angle_ranged.all())
    env.switch_style(0, obs)  # back to walk: its heading is not redrawn
    torch.testing.assert_close(env.task.target_dir, again.task.target_dir)
