"""The physics AMP environment: shapes, RSI, early termination, time-outs, terminal windows, AMP parity, resume."""

import math

import torch

from ampkit import rotations as R
from ampkit.envs import get_env, make_env
from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
from ampkit.features import amp_feature_dim, amp_features, library_windows


def _env(n=8, seed=0, **kw):
    return CharacterEnv(n, seed, CharacterEnvConfig(threads=1, **kw))


def test_shapes_and_registry():
    env = make_env("humanoid-imitate", 4, 0, threads=1)
    f = amp_feature_dim(env.spec)
    assert (env.obs_dim, env.action_dim, env.amp_obs_dim, env.max_episode_length) == (f, 28, 2 * f, 300)
    obs = env.reset()
    assert obs.shape == (4, f)
    obs, r, d, x = env.step(torch.zeros(4, 28))
    assert obs.shape == (4, f) and r.shape == (4,) and d.shape == (4,) and d.dtype == torch.bool
    assert x["amp_obs"].shape == (4, 2 * f) and x["terminal_obs"].shape == (4, f) and x["time_outs"].shape == (4,)
    assert torch.equal(r, torch.zeros(4))  # imitate: no task reward
    heading = make_env("humanoid-heading", 2, 0, threads=1)
    assert heading.obs_dim == f + 3 and get_env("humanoid-location").env_config.task.name == "location"
    heading.reset()
    goal, com0 = heading.task.target_dir.clone(), heading.com()[:, :2].clone()
    _, r_h, d_h, xh = heading.step(torch.zeros(2, 28))
    assert not bool(d_h.any()) and torch.equal(heading.task.target_dir, goal)  # seed 0: no reset, no new goal
    vel = (heading.com()[:, :2] - com0) / heading.dt
    torch.testing.assert_close(xh["task/speed_along"], (goal * vel).sum(-1).mean())
    torch.testing.assert_close(xh["task/target_speed"], heading.task.target_speed.mean())  # the same step's goals
    torch.testing.assert_close(r_h, torch.exp(-0.25 * (heading.task.target_speed - (goal * vel).sum(-1)).square()))
    assert "task/speed_along" not in x and "task/target_speed" not in x
    quad = make_env("quadruped-imitate", 2, 0, threads=1)
    o, _, _, xq = quad.step(torch.zeros(2, quad.action_dim))
    assert o.shape == (2, quad.obs_dim) and xq["amp_obs"].shape == (2, quad.amp_obs_dim)


def test_start_goal_spread_asks_each_start_for_its_reference_speed_and_evaluation_does_not():
    from ampkit.envs.tasks import TaskConfig
    from ampkit.train.recipes import make_config
    from ampkit.train.rollout import eval_env_for

    task = TaskConfig(name="heading", speed_range=(1.0, 4.0), start_goal_spread=0.0)
    env = make_env("humanoid-heading", 64, 3, threads=1, clips=("humanoid3d_walk", "humanoid3d_run"), task=task)
    env.reset()
    ref = env.lib.sample(env.clip_ids, env.start_time)  # the reference state each environment started from
    want = ref.root_lin_vel[:, :2].norm(dim=-1).clamp(1.0, 4.0).to(env.task.target_speed.dtype)
    torch.testing.assert_close(env.task.target_speed, want)
    h = env.heading(ref).to(env.task.target_dir.dtype)  # ahead of the start: along its facing
    torch.testing.assert_close(env.task.target_dir, torch.stack((h.cos(), h.sin()), dim=-1))
    run = env.clip_ids == 1
    assert 0 < int(run.sum()) < 64 and float(env.task.target_speed[run].min()) > 2.5  # run starts: run goals
    assert float(env.task.target_speed[~run].max()) < 2.0  # walk starts: walk goals
    cfg = make_config("humanoid-heading", **{"clips": ("humanoid3d_walk",), "env_config.task": task})
    assert eval_env_for(cfg, 2, 1.0, 0).cfg.task.start_goal_spread is None


def test_the_logged_target_speed_is_the_one_this_steps_speed_was_measured_against():
    from ampkit.envs.tasks import TaskConfig

    task = TaskConfig(name="heading", speed_range=(0.5, 3.0), change_seconds=1e-6)  # a new goal after every step
    env = make_env("humanoid-heading", 8, 0, threads=1, task=task)
    env.reset()
    for _ in range(3):
        asked = env.task.target_speed.clone()
        _, _, _, x = env.step(torch.zeros(8, env.action_dim))
        assert not torch.equal(env.task.target_speed, asked)  # redrawn after the step
        torch.testing.assert_close(x["target_speed"], asked, rtol=0, atol=0)
        torch.testing.assert_close(x["task/target_speed"], asked.mean())


def test_rsi_probability_and_history_parity_with_library():
    env = _env(256, rsi_prob=0.85)
    env.reset()
    frac = float((env.start_time > 0).float().mean())
    assert 0.78 < frac < 0.92  # binomial(256, 0.85): sd 0.022
    assert len(torch.unique(env.start_time)) > 150  # random times, not one frame
    # The history was refilled from the reference at the reset time ...
    want = library_windows(env.lib, env.spec, env.clip_ids, env.start_time, 2, env.dt)
    torch.testing.assert_close(env.history.buf, want)
    # ... and the simulator's state there has the same features as the library's frame.
    sim_frame = amp_features(env.state, env.spec)
    torch.testing.assert_close(sim_frame, want[:, 0], atol=2e-3, rtol=1e-3)
    start = _env(16, rsi_prob=0.0)
    start.reset()
    assert torch.equal(start.start_time, torch.zeros(16, dtype=torch.float64))


def _lying(env, ids):
    """Reference states turned onto their side and lowered to the floor."""
    s = env.lib.sample(torch.zeros(len(ids), dtype=torch.long), torch.zeros(len(ids), dtype=torch.float64))
    tilt = R.quat_from_axis_angle(
        torch.tensor([[1.0, 0.0, 0.0]]).expand(len(ids), 3), torch.full((len(ids),), math.pi / 2)
    )
    s.root_rot = R.quat_mul(tilt, s.root_rot)
    s.root_pos[:, 2] = 0.12
    s.root_lin_vel.zero_()
    return s


def test_early_termination_reset_and_terminal_window():
    env = _env(4)
    env.reset()
    for _ in range(2):
        env.step(torch.zeros(4, 28))
    env.sim.set_state(_lying(env, [0]), [0])
    steps_before = env.steps.clone()
    obs, _, dones, x = env.step(torch.zeros(4, 28))
    assert bool(dones[0]) and bool(x["fallen"][0]) and not bool(x["time_outs"][0])
    assert not bool(dones[1:].any())
    assert int(env.steps[0]) == 0 and torch.equal(env.steps[1:], steps_before[1:] + 1)
    f = env.frame_dim
    # terminal AMP window: its newest frame is the fallen state, before the reset ...
    torch.testing.assert_close(x["amp_obs"][0, :f], x["terminal_obs"][0, :f])
    assert float(x["terminal_obs"][0, 0]) < 0.3  # root height on the floor
    # ... while the history and the observation already belong to the new episode
    torch.testing.assert_close(
        env.history.buf[0], library_windows(env.lib, env.spec, env.clip_ids[:1], env.start_time[:1], 2, env.dt)[0]
    )
    assert float(obs[0, 0]) > 0.6


def test_no_early_termination_for_roll_clips_and_time_outs():
    roll = CharacterEnvConfig(clips=("humanoid3d_roll",))
    assert roll.termination_flags() == (False,) and CharacterEnvConfig().termination_flags() == (True,)
    env = _env(2, clips=("humanoid3d_roll",), max_episode_seconds=3 / 30)
    env.reset()
    env.sim.set_state(_lying(env, [0]), [0])
    dones = []
    for _ in range(3):
        _, _, d, x = env.step(torch.zeros(2, 28))
        dones.append(d)
    assert not bool(torch.stack(dones[:2]).any())  # lying on the floor does not end a roll episode
    assert bool(dones[2].all()) and bool(x["time_outs"].all())  # the time limit (3 steps) does


def test_state_dict_resumes_the_simulation_exactly():
    a, b = _env(4, seed=0), _env(4, seed=99)
    a.reset()
    b.reset()
    gen = torch.Generator().manual_seed(0)
    acts = [0.3 * torch.randn(4, 28, generator=gen) for _ in range(12)]
    for act in acts[:6]:
        a.step(act)
    b.load_state_dict(a.state_dict())
    for act in acts[6:]:
        oa, ra, da, xa = a.step(act)
        ob, rb, db, xb = b.step(act)
        assert torch.equal(oa, ob) and torch.equal(da, db) and torch.equal(xa["amp_obs"], xb["amp_obs"])
    assert torch.equal(a.sample_reference_amp_obs(8), b.sample_reference_amp_obs(8))


def test_trainer_masks_the_constant_neck_of_walk_and_run_only():
    """humanoid3d_walk never moves its neck; the discriminators of walk and run drop those features, jump's keep them.

    Per frame: feature 2 (a root-rotation component that no clip varies), the neck's 6D rotation
    (19-24) and its angular velocity (68-70); two frames per window.
    """
    from ampkit.train.config import TrainConfig, with_overrides
    from ampkit.train.recipes import RECIPES
    from ampkit.train.trainer import Trainer

    F = amp_feature_dim(get_env("humanoid-imitate").make(1, 0).spec)  # type: ignore[attr-defined]
    frame = [2, 19, 20, 21, 22, 23, 24, 68, 69, 70]
    defaults = RECIPES["humanoid-imitate"]
    cfg = with_overrides(TrainConfig(env="humanoid-imitate"), {**defaults, "num_envs": 2})
    tr = Trainer(cfg)
    disc = tr.prior.disc(0) if tr.prior is not None else None
    assert disc is not None and tr.masked_features == 20
    assert torch.nonzero(disc.feature_mask == 0).squeeze(-1).tolist() == frame + [F + i for i in frame]
    ms = Trainer(with_overrides(cfg, {"env": "humanoid-multistyle"}))
    assert ms.prior is not None
    masked = [int((ms.prior.disc(s).feature_mask == 0).sum()) for s in range(3)]  # type: ignore[union-attr]
    assert masked == [20, 20, 2]  # walk, run, jump
    off = with_overrides(cfg, {"amp.mask_constant_features": False})
    untouched = Trainer(off)
    assert untouched.prior.disc(0).feature_mask.min() == 1.0  # type: ignore[union-attr]
    # the mask's reference draws come from their own source: the first resets are the same with it or without
    assert torch.equal(untouched.obs, tr.obs)


def test_adaptive_starts_learn_where_episodes_fall_and_resume_exactly():
    from ampkit.envs.adaptive_starts import AdaptiveStartConfig

    cfg = AdaptiveStartConfig(bin_seconds=0.25, decay=0.5, uniform=0.0, lookback_bins=0)
    a, b = _env(4, seed=0, adaptive_starts=cfg), _env(4, seed=99, adaptive_starts=cfg)
    a.reset()
    b.reset()
    start = float(a.start_time[0])
    a.sim.set_state(_lying(a, [0]), [0])
    _, _, d, x = a.step(torch.zeros(4, 28))
    assert bool(d[0]) and bool(x["fallen"][0]) and not bool(d[1:].any())
    bin0 = int(start // 0.25)
    want = torch.zeros_like(a.starts.rates)
    want[0, bin0] = 0.5  # one ended episode, fell: 0.5 * 0 + 0.5 * 1
    torch.testing.assert_close(a.starts.rates, want)
    # with uniform 0 and one bin with falls, every later random start lies in that bin
    t = a.starts.sample_times(torch.zeros(64, dtype=torch.long), torch.Generator().manual_seed(1))
    assert bool(((t >= bin0 * 0.25) & (t < (bin0 + 1) * 0.25)).all())
    b.load_state_dict(a.state_dict())
    torch.testing.assert_close(b.starts.rates, a.starts.rates)
    gen = torch.Generator().manual_seed(0)
    for _ in range(8):
        act = 0.3 * torch.randn(4, 28, generator=gen)
        oa, _, da, _ = a.step(act)
        ob, _, db, _ = b.step(act)
        assert torch.equal(oa, ob) and torch.equal(da, db)
    assert torch.equal(a.start_time, b.start_time) and torch.equal(a.starts.rates, b.starts.rates)


def test_global_obs_gives_world_frame_features_to_the_discriminator_and_the_policy():
    # the design's switch: heading alignment off, in the reference windows, the history and the observation
    env, local = _env(4, global_obs=True), _env(4)
    f = env.frame_dim
    clips, times = torch.zeros(4, dtype=torch.long), torch.tensor([0.1, 0.4, 0.7, 1.0], dtype=torch.float64)
    want = library_windows(env.lib, env.spec, clips, times, env.cfg.history, env.dt, global_obs=True)
    torch.testing.assert_close(env.windows(clips, times), want, rtol=0, atol=0)
    assert not torch.allclose(local.windows(clips, times), want, atol=1e-3)
    env.reset_to(torch.arange(4), clips, times)
    obs, _, _, extras = env.step(torch.zeros(4, env.action_dim))
    frame = amp_features(env.state, env.spec, global_obs=True)
    torch.testing.assert_close(obs[:, :f], frame, rtol=0, atol=0)
    torch.testing.assert_close(extras["amp_obs"].reshape(4, -1, f)[:, 0], frame, rtol=0, atol=0)  # newest first
