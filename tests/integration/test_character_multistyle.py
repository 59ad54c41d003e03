"""Multi-style character environments: commands in the observation, per-style references and resets,
data-free skills, mid-episode switching, exact resume, a Trainer smoke run and the eval confusion matrix."""

import dataclasses
import json
import math

import numpy as np
import pytest
import torch
from scipy.stats import binomtest, kstest

from ampkit import cli
from ampkit.adversarial.config import AMPConfig
from ampkit.adversarial.prior import StylePrior
from ampkit.characters import get_character
from ampkit.envs import get_env, make_env
from ampkit.envs.character_multistyle import (
    CharacterMultiStyleConfig,
    CharacterMultiStyleEnv,
    CharacterStyle,
    per_style_speeds,
)
from ampkit.errors import ConfigError
from ampkit.eval.style_classifier import confusion_matrix, fit_style_classifier
from ampkit.features import amp_feature_dim, amp_features, library_windows
from ampkit.motion.clip import load_clip
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

WALK, RUN, JUMP = 0, 1, 2


def clip_mean_speed(name):
    """Time-weighted mean root speed (m/s) of a clip from finite differences of its raw frames."""
    c = load_clip(name)
    dt = np.asarray(c.frame_dt)[: c.num_frames - 1]
    speed = np.linalg.norm(np.diff(c.root_pos, axis=0), axis=1) / dt
    return float((speed * dt).sum() / dt.sum())


def lerped_speed_quantiles(name, qs, n=200_000, seed=0):
    """Quantiles of the root speed at uniform random times of a clip, from its raw frames in numpy.

    Frame velocities are forward differences (the last frame repeats the last one), blended linearly
    between frames, as a window's newest frame sees them.
    """
    c = load_clip(name)
    dt = np.asarray(c.frame_dt, dtype=np.float64)[: c.num_frames - 1]
    v = np.diff(np.asarray(c.root_pos, dtype=np.float64), axis=0) / dt[:, None]
    v = np.concatenate((v, v[-1:]))
    rng = np.random.default_rng(seed)
    seg = rng.choice(len(dt), size=n, p=dt / dt.sum())  # uniform in time: segments by their length
    a = rng.uniform(size=n)[:, None]
    return np.quantile(np.linalg.norm((1 - a) * v[seg] + a * v[seg + 1], axis=1), qs)


def root_speed(windows):
    """``[n]`` newest-frame root speed of ``[n, K * F]`` windows (features 7:10: root velocity, heading frame)."""
    return windows[:, 7:10].norm(dim=-1)


def test_observation_ends_with_the_one_hot_command_after_the_frame_and_goal():
    env = make_env("humanoid-multistyle", 32, 0, threads=1)
    f = amp_feature_dim(env.spec)
    assert env.obs_dim == f + 3 + 3 and env.num_styles == 3 and env.style_names == ("walk", "run", "jump")
    obs = env.reset()
    assert obs.shape == (32, f + 6)
    torch.testing.assert_close(obs[:, :f], amp_features(env.state, env.spec))  # frame first, then the goal
    speed = env.task.target_speed
    assert torch.equal(obs[:, f + 2], speed)
    # drawn uniformly over each commanded style's own range: walk (0.5, 1.5), run (2.5, 4.5), jump (0.3, 1.0)
    lo_hi = torch.tensor([[0.5, 1.5], [2.5, 4.5], [0.3, 1.0]], dtype=torch.float64)[env.command.ids]
    u = (speed.double() - lo_hi[:, 0]) / (lo_hi[:, 1] - lo_hi[:, 0])
    assert float(u.min()) >= 0.0 and float(u.max()) <= 1.0
    assert kstest(u.numpy(), "uniform").pvalue > 0.01  # a draw from the shared (0.5, 3.5) fails both checks
    assert torch.equal(obs[:, -3:], torch.nn.functional.one_hot(env.command.ids, 3).float())
    assert len(torch.unique(env.command.ids)) == 3
    before = env.command.ids.clone()
    for _ in range(40):  # falls happen, so reset rows get their new command in the observation too
        obs, _, dones, extras = env.step(torch.zeros(32, 28))
        assert torch.equal(extras["style_ids"], before)
        assert torch.equal(obs[:, -3:].argmax(-1), env.command.ids)
        before = env.command.ids.clone()
    assert dones.dtype == torch.bool


def test_reference_windows_of_each_style_come_from_its_own_clips():
    env = make_env("humanoid-multistyle", 2, 0, threads=1)
    ref = env.sample_reference_amp_obs_styles(4000)
    assert set(ref) == {WALK, RUN, JUMP} and ref[WALK].shape == (4000, env.amp_obs_dim)
    speed = {s: root_speed(w) for s, w in ref.items()}
    # Mean root speed of each style's windows = its clip's, from the raw frames (1.0, 3.6, 1.2 m/s).
    for s, name in ((WALK, "humanoid3d_walk"), (RUN, "humanoid3d_run"), (JUMP, "humanoid3d_jump")):
        assert abs(float(speed[s].mean()) - clip_mean_speed(name)) < 0.03 * clip_mean_speed(name)
    assert abs(float(speed[WALK].mean()) - 0.99) < 0.03 and abs(float(speed[RUN].mean()) - 3.63) < 0.1
    # Not a mixture: the run's slow tail (5% quantile) and the walk's fast tail (95%) are those of their
    # own clips, from the raw frames, and the run's slow tail is faster than the walk's fast tail.
    run_q05, walk_q95 = float(speed[RUN].quantile(0.05)), float(speed[WALK].quantile(0.95))
    want_run = lerped_speed_quantiles("humanoid3d_run", 0.05)
    want_walk = lerped_speed_quantiles("humanoid3d_walk", 0.95)
    # measured: run 2.786 m/s (frames 2.787), walk 1.225 (frames 1.225)
    assert abs(run_q05 - want_run) < 0.01 * want_run and abs(walk_q95 - want_walk) < 0.01 * want_walk
    assert run_q05 > 2 * walk_q95


def test_data_free_style_has_no_reference_and_zero_style_reward():
    env = make_env("quadruped-multistyle", 64, 0, threads=1)
    assert env.has_data == (True, False) and env.style_names == ("walk", "free")
    assert set(env.sample_reference_amp_obs_styles(16)) == {0}
    env.reset()
    free = env.command.ids == 1
    assert free.any() and (~free).any()
    assert torch.equal(env.clip_ids, torch.zeros(64, dtype=torch.long))  # data-free starts from the walk clip
    _, _, _, extras = env.step(torch.zeros(64, env.action_dim))
    torch.manual_seed(0)
    prior = StylePrior(env.amp_obs_dim, AMPConfig(hidden=(16,), reward_kind="lsgan", reward_scale=2.0), env.has_data)
    x, ids = extras["amp_obs"], extras["style_ids"]
    r = prior.reward(x, ids)
    data_free = ids == 1
    assert prior.disc(1) is None and prior.disc(0) is not None
    assert torch.equal(r[data_free], torch.zeros(int(data_free.sum())))
    with torch.no_grad():  # the walk style is scored by its own discriminator: 2 max(0, 1 - 0.25 (d - 1)^2)
        d = prior.disc(0)(x[~data_free])
    torch.testing.assert_close(r[~data_free], 2 * (1 - 0.25 * (d - 1).square()).clamp(min=0))
    assert float(r[~data_free].abs().sum()) > 0


@pytest.mark.parametrize("p", [0.0, 1.0])
def test_switching_probability_one_redraws_every_step_and_zero_never(p):
    env = make_env("humanoid-multistyle", 64, 1, threads=1, switch_prob=p)
    env.reset()
    changed = total = 0
    for _ in range(20):
        before = env.command.ids.clone()
        obs, _, dones, extras = env.step(torch.zeros(64, 28))
        assert torch.equal(obs[:, -3:].argmax(-1), env.command.ids)
        live = ~dones  # a reset draws a fresh command anyway
        assert torch.equal(extras["terminal_obs"][live], obs[live])  # a rollout's last step bootstraps from it
        changed += int((env.command.ids != before)[live].sum())
        total += int(live.sum())
    if p == 0.0:
        assert changed == 0
    else:  # redrawn every step, uniformly over 3 styles: it changes with probability 2/3
        assert total > 800 and binomtest(changed, total, 2 / 3).pvalue > 0.01


def test_resets_start_from_the_commanded_styles_clip():
    env = make_env("humanoid-multistyle", 256, 2, threads=1, rsi_prob=1.0)
    env.reset()
    s = env.command.ids
    assert torch.equal(env.clip_ids, s)  # one clip per style, in style order
    # The history is the reference window of that clip at the start time ...
    want = library_windows(env.lib, env.spec, env.clip_ids, env.start_time, 2, env.dt)
    torch.testing.assert_close(env.history.buf, want)
    # ... and the simulator state moves as that clip does at that time (run ~3.6 m/s, walk ~1.0 m/s).
    ref = env.lib.sample(env.clip_ids, env.start_time)
    torch.testing.assert_close(env.state.root_lin_vel.float(), ref.root_lin_vel, atol=1e-4, rtol=0)
    v = env.state.root_lin_vel.norm(dim=-1)
    assert float(v[s == RUN].mean()) > 3 * float(v[s == WALK].mean())
    env.force_style(RUN)
    env.reset()
    assert torch.equal(env.command.ids, torch.full((256,), RUN)) and torch.equal(env.clip_ids, env.command.ids)
    env.force_style(None)
    start = make_env("humanoid-multistyle", 8, 3, threads=1, rsi_prob=0.0)
    start.reset()
    assert torch.equal(start.start_time, torch.zeros(8, dtype=torch.float64))
    first = start.lib.sample(start.clip_ids, torch.zeros(8))
    torch.testing.assert_close(start.state.root_pos.float(), first.root_pos, atol=1e-4, rtol=0)
    # reset_at commands the style that owns each clip (the DTW evaluation runs clip c under its style)
    obs = start.reset_at(torch.tensor([2, 1, 0, 2, 1, 0, 0, 0]), torch.zeros(8))
    assert torch.equal(obs[:, -3:].argmax(-1), torch.tensor([2, 1, 0, 2, 1, 0, 0, 0]))


def test_config_checks():
    with pytest.raises(ConfigError, match="--clip cannot replace"):
        make_env("humanoid-multistyle", 2, 0, clips=("humanoid3d_walk",))
    with pytest.raises(ConfigError, match="at least one style needs reference clips"):
        CharacterMultiStyleConfig(styles=(CharacterStyle("a"),))
    with pytest.raises(ConfigError, match="unique"):
        CharacterMultiStyleConfig(styles=(CharacterStyle("a", ("humanoid3d_walk",)), CharacterStyle("a")))
    with pytest.raises(ConfigError, match="data-free"):
        CharacterStyle("free", early_termination=True)
    cfg = CharacterMultiStyleConfig(
        styles=(CharacterStyle("roll", ("humanoid3d_roll",)), CharacterStyle("walk", ("humanoid3d_walk",), False))
    )
    assert cfg.clips == ("humanoid3d_roll", "humanoid3d_walk") and cfg.termination_flags() == (False, False)
    assert get_env("humanoid-multistyle").env_config.termination_flags() == (True, True, True)


def test_after_a_switch_falls_are_judged_by_the_new_styles_clips():
    env = make_env("humanoid-multistyle", 4, 0, threads=1)
    names = env.sim.skeleton.body_names
    knees = [names.index("right_knee"), names.index("left_knee")]
    walk, run = env.style_names.index("walk"), env.style_names.index("run")
    obs = env.reset_at(torch.zeros(4, dtype=torch.long), torch.zeros(4, dtype=torch.float64))  # walk starts
    ok, ends = env.fall_rules()
    assert not bool(ok[:, knees].any()) and bool(ends.all())  # under walk a shin on the floor is a fall
    env.switch_style(run, obs)
    ok, ends = env.fall_rules()  # the run clip brings its shins within the ground margin: they may touch
    assert bool(ok[:, knees].all()) and bool(ends.all())
    torch.testing.assert_close(ok, env.ground_ok[env.lib.clip_names.index("humanoid3d_run")].expand(4, -1))
    env.switch_style(walk, obs)  # back to the start clip's own style: its own rules
    torch.testing.assert_close(env.fall_rules()[0], env.ground_ok[env.clip_ids])
    # a style whose clips never end an episode keeps falls from ending one after a switch into it
    cfg = CharacterMultiStyleConfig(
        styles=(CharacterStyle("walk", ("humanoid3d_walk",)), CharacterStyle("roll", ("humanoid3d_roll",))),
        threads=1,
    )
    g = torch.Generator().manual_seed(0)
    actions = [0.8 * torch.randn(8, 28, generator=g) for _ in range(60)]  # shaking: the walker falls
    ended = []
    for switch in (False, True):
        e = CharacterMultiStyleEnv(8, 0, cfg)
        o = e.reset_at(torch.zeros(8, dtype=torch.long), torch.zeros(8, dtype=torch.float64))
        if switch:
            e.switch_style(1, o)
        ended.append(sum(int(e.step(a)[3]["terminated"].sum()) for a in actions))
    assert ended[0] > 0 and ended[1] == 0


def test_exact_resume_round_trip_is_bit_exact():
    def run(env, actions):
        out = []
        for a in actions:
            obs, r, d, x = env.step(a)
            out.append((obs, r, d, x["amp_obs"], x["style_ids"], x["terminal_obs"]))
        return out

    gen = torch.Generator().manual_seed(0)
    actions = [0.3 * torch.randn(12, 28, generator=gen) for _ in range(30)]
    a = make_env("humanoid-multistyle", 12, 5, threads=1, switch_prob=0.3)
    a.reset()
    run(a, actions[:10])
    saved = a.state_dict()
    first = run(a, actions[10:])
    b = make_env("humanoid-multistyle", 12, 77, threads=1, switch_prob=0.3)
    b.reset()
    b.load_state_dict(saved)
    second = run(b, actions[10:])
    assert any(bool(x[2].any()) for x in first)  # resets (new commands, new starts) happened after the save
    for x, y in zip(first, second, strict=True):
        for u, v in zip(x, y, strict=True):
            assert torch.equal(u, v)
    with pytest.raises(ConfigError, match="multi-style"):
        b.load_state_dict({k: v for k, v in saved.items() if k != "command_ids"})


TINY = {"num_envs": 12, "rollout_steps": 8, "ppo.minibatches": 2, "ppo.epochs": 1, "threads": 1,
        "ppo.actor_hidden": (32,), "ppo.critic_hidden": (32,), "amp.hidden": (32,), "amp.replay_capacity": 512,
        "keep_checkpoints": 0, "eval_every": 0}  # fmt: skip


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("ms") / "run"
    trainer = Trainer(make_config("humanoid-multistyle", steps=3 * 12 * 8, seed=0, **TINY), run)
    trainer.train(progress=False)
    return run, trainer


def test_trainer_smoke_logs_per_style_discriminator_stats(tiny_run):
    run, trainer = tiny_run
    assert trainer.iteration == 3 and trainer.prior is not None and trainer.prior.num_styles == 3
    lines = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    assert len(lines) == 3
    # One discriminator step per iteration (0.5 updates x 1 epoch x 2 minibatches) on 48 real and 48 policy
    # windows (96 per rollout / 2 minibatches): each accuracy is a count of windows out of 48.
    for s in range(3):
        for stat in ("acc_real", "acc_fake"):
            vals = [x[f"disc/style{s}/{stat}"] for x in lines if f"disc/style{s}/{stat}" in x]
            assert len(vals) == 3 and all(abs(48 * v - round(48 * v)) < 1e-6 and 0 <= v <= 1 for v in vals)
    assert all("reward/style" in x and "reward/task" in x for x in lines)
    # each style's speed towards its goals and its target speed, per iteration: targets inside its own range
    for name, (lo, hi) in (("walk", (0.5, 1.5)), ("run", (2.5, 4.5)), ("jump", (0.3, 1.0))):
        assert all(lo <= x[f"task/{name}/target_speed"] <= hi for x in lines)


def test_per_style_speeds_hand_values():
    along = torch.tensor([1.0, 0.0, 3.0, 0.5])
    target = torch.tensor([1.2, 0.6, 3.0, 0.8])
    out = per_style_speeds(along, target, torch.tensor([0, 2, 0, 2]), ("walk", "run", "free"))
    want = {"walk": (2.0, 2.1), "run": (0.0, 0.0), "free": (0.25, 0.7)}  # run: no environment has it
    for name, (a, t) in want.items():
        torch.testing.assert_close(out[f"task/{name}/speed_along"], torch.tensor(a))
        torch.testing.assert_close(out[f"task/{name}/target_speed"], torch.tensor(t))


def test_reference_classifier_separates_the_humanoid_styles():
    env = make_env("humanoid-multistyle", 2, 9, threads=1)
    clf = fit_style_classifier(env.sample_reference_amp_obs_styles(1500))
    test = env.sample_reference_amp_obs_styles(1000)
    m = confusion_matrix(
        torch.cat([torch.full((1000,), s) for s in test]), torch.cat([clf.predict(w) for w in test.values()]), 3
    )
    assert float(m.diagonal().min()) > 0.99  # measured: 1.0, 1.0, 1.0


def test_eval_json_reports_the_confusion_and_distance_matrices(tiny_run, capsys, monkeypatch):
    from independent_metrics import episode_pose_error, frechet_distance

    from ampkit.eval import character_eval, multistyle

    run, _ = tiny_run
    episodes, pairs = [], []  # what the evaluation measured, kept to recompute its numbers
    run_episodes, distance = character_eval.run_episodes, multistyle.style_distance

    def kept_episodes(*args):
        episodes.extend(out := run_episodes(*args))
        return out

    def kept_distance(w, ref, floor):
        pairs.append((w, ref, floor))
        return distance(w, ref, floor=floor)

    monkeypatch.setattr(character_eval, "run_episodes", kept_episodes)
    monkeypatch.setattr(multistyle, "style_distance", kept_distance)
    capsys.readouterr()
    assert cli.main(["eval", str(run), "--json", "--num-envs", "4", "--steps", "10", "--seconds", "0.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    m = torch.tensor(out["style_confusion"], dtype=torch.float64)
    assert m.shape == (3, 3) and torch.allclose(m.sum(-1), torch.ones(3, dtype=torch.float64))
    assert out["style_names"] == ["walk", "run", "jump"]
    assert out["style_accuracy"] == pytest.approx(float(m.diagonal().mean()), abs=1e-12)  # every style has data
    # Row i, column j: command i's windows against style j's reference, by the FID formula with scipy, each
    # feature's spread raised to the character evaluation's 0.05 (rad, m, m/s, rad/s).
    dist = out["style_distance_matrix"]
    assert len(pairs) == 9 and [len(row) for row in dist] == [3, 3, 3]
    assert out["style_distance_std_floor"] == 0.05 and all(floor == 0.05 for *_, floor in pairs)
    for k, (w, ref, _) in enumerate(pairs):
        assert dist[k // 3][k % 3] == pytest.approx(frechet_distance(w, ref, floor=0.05), rel=1e-6)
    # Per feature group, each command's windows against its own style's reference (the diagonal's pairs).
    spec = get_character("humanoid")
    f = amp_feature_dim(spec)
    root = [k * f + i for k in range(2) for i in range(13)]  # 13 root features per frame, two frames a window
    assert set(out["style_distance_groups"]) == {"root", "joint_rot", "joint_vel", "end_effectors"}  # the episodes'
    for s, groups in enumerate(out["style_distance_groups_by_command"]):
        w, ref, _ = pairs[4 * s]
        assert set(groups) == {"root", "joint_rot", "joint_vel", "end_effectors"}
        assert groups["root"] == pytest.approx(frechet_distance(w[:, root], ref[:, root], floor=0.05), rel=1e-6)
    # The pose error: the mean over the 24 deterministic episodes (3 clips x (4 phases + 4 RSI), 16 frames
    # each) of each one's DTW pose error, recomputed in numpy.
    assert len(episodes) == 24 and all(len(ep.policy.root_pos) == 16 for ep in episodes)
    offset = get_character(episodes[0].character).heading_offset
    errors = [episode_pose_error(ep.policy.as_dict(), ep.reference.as_dict(), offset) for ep in episodes]
    assert out["pose_error_dtw"] == pytest.approx(float(np.mean(errors)), rel=1e-9)
    # `--goal clip` by default: every walk episode is asked for the walk clip's own 1.23859 m per 1.266616 s loop,
    # and keeps it: no command switches by chance (switch_prob 0.005 redrew one of the 8 before 2026-12-24)
    assert out["eval_goal"] == "clip"
    walks = [ep.target_speed for ep in episodes if ep.clip == "humanoid3d_walk"]
    assert len(walks) == 8 and all(torch.allclose(t.double(), torch.full_like(t.double(), 1.23859 / 1.266616),
                                                  rtol=1e-5) for t in walks)  # fmt: skip
    # goals held straight ahead per style at the ends and middle of its own speeds (the data-free styles' clip)
    held = out["held_goals"]
    assert list(held) == ["walk", "run", "jump"]
    assert [held[n]["held_speeds"] for n in held] == [[0.5, 1.0, 1.5], [2.5, 3.5, 4.5], [0.3, 0.65, 1.0]]
    assert out["held_speed_ratio"] == {n: h["held_speed_ratio"] for n, h in held.items()}


def test_env_class_is_used_for_overridden_builds():
    env = make_env("quadruped-multistyle", 2, 0, threads=1, rsi_prob=0.0)
    assert isinstance(env, CharacterMultiStyleEnv) and env.cfg.rsi_prob == 0.0


def test_trainer_on_the_quadruped_trains_only_the_walk_discriminator():
    t = Trainer(make_config("quadruped-multistyle", steps=2 * 12 * 8, seed=1, **TINY))
    stats = t.iterate()
    assert t.prior is not None and t.prior.has_data == (True, False) and list(t.prior.discs) == ["0"]
    assert "disc/style0/acc_real" in stats and not any(k.startswith("disc/style1/") for k in stats)
    free = t.style_ids.reshape(-1) == 1
    assert free.any()
    # the data-free style's transitions were rewarded by the task alone: w_task * r_task
    st = t.storage
    torch.testing.assert_close(
        st.rewards.reshape(-1)[free], t.cfg.amp.w_task * st.task_rewards.reshape(-1)[free], rtol=1e-6, atol=1e-7
    )
    # while the walk style also earns w_style * its discriminator's reward, 2 (-log(max(1 - sigmoid(d), 1e-4)))
    # (the recipe's "gail" kind, scale 2) from the discriminator after this iteration's update, as rewarded
    walk = st.rewards.reshape(-1)[~free] - t.cfg.amp.w_task * st.task_rewards.reshape(-1)[~free]
    with torch.no_grad():
        d = t.prior.disc(0)(st.amp_obs.reshape(-1, st.amp_obs.shape[-1])[~free]).double()
    want = 2.0 * -torch.log(torch.clamp(1.0 - torch.sigmoid(d), min=1e-4))
    assert (t.cfg.amp.reward_kind, t.cfg.amp.reward_scale) == ("gail", 2.0)
    torch.testing.assert_close(walk.double(), t.cfg.amp.w_style * want, rtol=1e-5, atol=1e-6)
    # the log's per-style style reward: walk's is its discriminator's mean, the data-free style's is 0
    assert stats["reward/style1"] == 0.0
    mean = torch.tensor(stats["reward/style0"], dtype=torch.float64)
    torch.testing.assert_close(mean, want.mean(), rtol=1e-5, atol=0)
    pooled = stats["reward/style0"] * float((~free).float().mean())  # weighted by each style's share of windows
    assert stats["reward/style"] == pytest.approx(pooled, rel=1e-5)


def test_a_switch_redraws_the_target_speed_from_the_new_styles_range_at_once():
    env = make_env("humanoid-multistyle", 64, 3, threads=1)
    f = amp_feature_dim(env.spec)
    env.reset()
    ranges = torch.tensor([[0.5, 1.5], [2.5, 4.5], [0.3, 1.0]])
    switches = 0
    for _ in range(60):
        before = env.command.ids.clone()
        obs, _, dones, _ = env.step(torch.zeros(64, env.action_dim))
        switched = (env.command.ids != before) & ~dones
        switches += int(switched.sum())
        speed, r = env.task.target_speed, ranges[env.command.ids]
        assert bool(((speed >= r[:, 0]) & (speed <= r[:, 1])).all())  # every env, switched or not, after resets
        assert torch.equal(obs[:, f + 2], speed)  # the observation already holds the new speed
    assert switches >= 5  # switch_prob 0.005 over 64 x 60 steps: about 13 expected, 2/3 to another style


def test_quadruped_gaits_command_pace_trot_and_a_data_free_style():
    from ampkit.motion.formats import dog_json

    names, why = dog_json.available_clips()
    if "dog_pace" not in names:
        pytest.skip(why)
    env = make_env("quadruped-gaits", 48, 1, threads=1)
    assert env.style_names == ("pace", "trot", "free") and env.has_data == (True, True, False)
    assert env.lib.clip_names == ["dog_pace_planted", "dog_trot_planted"]
    ref = env.sample_reference_amp_obs_styles(2000)
    assert sorted(ref) == [0, 1]  # no reference windows for the data-free style
    # the trot's reference windows move faster than the pace's (1.40 against 0.83 m/s net, planted clips)
    assert float(root_speed(ref[1]).mean()) > 1.3 * float(root_speed(ref[0]).mean())
    env.reset()
    speed, ids = env.task.target_speed, env.command.ids
    r = torch.tensor([[0.61, 1.07], [1.12, 1.67], [0.3, 1.0]])[ids]
    assert bool(((speed >= r[:, 0]) & (speed <= r[:, 1])).all()) and len(torch.unique(ids)) == 3
    # every gait's heading on the robot trackers' exp(-4 e^2): at rest the reward is exp(-4 v*^2)
    at_rest = env.task.reward(torch.zeros(48, 2), torch.zeros(48, 2))
    torch.testing.assert_close(at_rest, torch.exp(-4.0 * speed**2))
    obs, _, _, extras = env.step(torch.zeros(48, env.action_dim))
    assert torch.equal(extras["style_ids"], ids) and bool(torch.isfinite(obs).all())


def test_episodes_started_at_a_clip_get_its_styles_target_speeds():
    # evaluation starts episodes at chosen clips (reset_at): each env is commanded its clip's style, and
    # its target speed must come from that style's range, not from the task's shared 0.5-3.5
    env = make_env("humanoid-multistyle", 60, 5, threads=1)
    env.reset()
    clips = torch.arange(60) % 3  # walk, run, jump clips in turn
    for _ in range(2):  # twice: the second time each env held another style before
        env.reset_at(clips, torch.zeros(60, dtype=torch.float64))
        ranges = torch.tensor([[0.5, 1.5], [2.5, 4.5], [0.3, 1.0]])[env.command.ids]
        speed = env.task.target_speed
        assert torch.equal(env.command.ids, clips)
        assert bool(((speed >= ranges[:, 0]) & (speed <= ranges[:, 1])).all())
        clips = (clips + 1) % 3


def test_a_style_can_reward_its_heading_with_its_own_kernel():
    walk = CharacterStyle("walk", ("humanoid3d_walk",), speed_range=(1.0, 1.0))
    free = CharacterStyle("free", speed_range=(0.5, 0.5), speed_kernel=4.0)
    task = dataclasses.replace(
        get_env("humanoid-multistyle").env_config.task, speed_error="absolute", speed_kernel=0.25
    )
    cfg = CharacterMultiStyleConfig(styles=(walk, free), task=task, threads=1)
    env = CharacterMultiStyleEnv(2, 0, cfg)
    env.reset()
    env.switch_style(0, torch.zeros(2, env.obs_dim))
    env.command.force(None)
    env.command.ids[:] = torch.tensor([0, 1])
    env._after_switch(torch.tensor([False, True]), torch.zeros(2, env.obs_dim))  # env 1 now free
    torch.testing.assert_close(env.task.kernels, torch.tensor([0.25, 4.0]))  # the task's own 0.25 for walk
    # at rest: walk asks 1.0 m/s -> exp(-0.25), free asks 0.5 m/s -> exp(-4 * 0.25)
    r = env.task.reward(torch.zeros(2, 2), torch.zeros(2, 2))
    torch.testing.assert_close(r, torch.tensor([math.exp(-0.25), math.exp(-1.0)]))
    # the registry's relative error: at rest each is 1 (all of its target) -> exp(-k)
    env.task.cfg = dataclasses.replace(task, speed_error="relative")
    r = env.task.reward(torch.zeros(2, 2), torch.zeros(2, 2))
    torch.testing.assert_close(r, torch.tensor([math.exp(-0.25), math.exp(-4.0)]))
    state = env.state_dict()
    other = CharacterMultiStyleEnv(2, 1, cfg)
    other.load_state_dict(state)
    torch.testing.assert_close(other.task.kernels, env.task.kernels)  # exact resume keeps them
    with pytest.raises(ConfigError, match="speed_kernel=0.0: must be positive"):
        CharacterStyle("free", speed_kernel=0.0)


def test_evaluation_episodes_keep_their_command_while_training_ones_switch():
    from ampkit.train.rollout import character_env_for, eval_env_for

    cfg = make_config("humanoid-multistyle")  # switch_prob 0.005 a step: about 12 redraws in 8 x 300 steps
    clips, times = torch.tensor([0, 1, 2, 0, 1, 2, 0, 1]), torch.zeros(8, dtype=torch.float64)
    alike = {"rsi_prob": 0.0, "early_termination": (False,) * 3, "max_episode_seconds": 11.0}  # no resets either
    for env, switches in ((eval_env_for(cfg, 8, 10.0, 0), False), (character_env_for(cfg, 8, 0, **alike), True)):
        env.reset_at(clips, times)
        start = env.command.ids.clone()
        assert start.tolist() == [0, 1, 2, 0, 1, 2, 0, 1]  # each clip's own style
        changed = False
        for _ in range(300):
            env.step(torch.zeros(8, env.action_dim))
            changed |= bool((env.command.ids != start).any())
        assert changed == switches


@pytest.mark.parametrize("name", ["humanoid-multistyle", "quadruped-multistyle", "quadruped-gaits"])
def test_no_multistyle_heading_task_pays_a_standing_robot_much(name):
    # the failure issue 16 recorded: under exp(-0.25 e^2) at slow targets standing earns nearly the full
    # task reward (quadruped-multistyle's 0.1-0.6 m/s: 0.965 on average), and a data-free style learns to stand
    from ampkit.envs.tasks import heading_reward

    cfg = get_env(name).env_config
    relative = cfg.task.speed_error == "relative"
    for style in cfg.styles:
        low, high = style.speed_range or cfg.task.speed_range
        v = torch.linspace(low, high, 101)
        k = style.speed_kernel or cfg.task.speed_kernel
        standing = heading_reward(torch.tensor([[1.0, 0.0]]).expand(101, 2), v, torch.zeros(101, 2), k, relative)
        assert float(standing.mean()) < 0.3, (style.name, float(standing.mean()))
