"""benchmarks/fall_causes.py (falls by the time since the last goal change) and start_falls.py, by hand counts."""

import math

import numpy as np
import pytest
import torch

from bench_modules import benchmark_module

fc = benchmark_module("fall_causes")
INF = math.inf


def test_falls_and_watched_time_split_at_the_window():
    # 2 envs x 6 steps at 0.5 s a step, window 2 steps. Env 0: a change at t=1, a fall at t=2 (1 step after it:
    # near), then a new episode with no change and a fall at t=5 (away). Env 1: no change at all, no fall.
    since = np.array([[INF, INF], [0, INF], [1, INF], [INF, INF], [INF, INF], [INF, INF]])
    fell = np.zeros((6, 2), dtype=bool)
    fell[2, 0] = fell[5, 0] = True
    r = fc.split_rates(since, fell, window=2, dt=0.5)
    # near: env 0 at t=1 and t=2 -> 2 steps = 1 s; away: the other 10 steps = 5 s
    assert r["falls_near"] == 1 and r["falls_away"] == 1
    assert r["minutes_near"] == pytest.approx(1 / 60) and r["minutes_away"] == pytest.approx(5 / 60)
    assert r["rate_near"] == pytest.approx(60.0) and r["rate_away"] == pytest.approx(12.0)
    assert r["share_falls_near"] == 0.5 and r["share_time_near"] == pytest.approx(1 / 6)


def test_no_falls_and_no_near_time_give_nan_not_a_division_error():
    r = fc.split_rates(np.full((3, 2), INF), np.zeros((3, 2), dtype=bool), window=5, dt=1 / 30)
    assert math.isnan(r["rate_near"]) and math.isnan(r["share_falls_near"])
    assert r["rate_away"] == 0.0 and r["share_time_near"] == 0.0


def test_turn_degrees_is_signed_counter_clockwise():
    before = torch.tensor([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    s = math.sqrt(0.5)
    after = torch.tensor([[0.0, 1.0], [0.0, -1.0], [-s, s], [-1.0, 0.0]])
    torch.testing.assert_close(fc.turn_degrees(before, after), torch.tensor([90.0, -90.0, 45.0, 180.0]))


def test_fall_rates_by_seconds_into_the_episode():
    # 1 env, dt 1 s, ages 1..4 then a new episode 1..2; a fall at age 4; bins (0, 2] and (2, 4]
    age = np.array([[1], [2], [3], [4], [1], [2]], dtype=float)
    fell = np.array([[False], [False], [False], [True], [False], [False]])
    rates = fc.rates_by_age(age, fell, [0.0, 2.0, 4.0, 6.0], dt=1.0)
    # (0, 2]: 4 watched seconds, no fall; (2, 4]: 2 s and one fall = 30 a minute; (4, 6]: never watched
    assert rates[0] == 0.0 and rates[1] == pytest.approx(30.0) and math.isnan(rates[2])


def test_falls_count_against_the_state_lag_steps_before():
    # 1 env, dt 1 s, lag 1. Episodes: t=0-2 (falls at t=2, age 3: counts against t=1, value 50), t=3 (falls at
    # once, age 1 <= lag: left out), t=4-5. Watched: a step whose next step is in its episode -> t=0, 1, 4
    # (t=2 and 3 end their episodes: a fall after them would be another episode's; t=5 is the last) ->
    # values 10, 50, 10 -> 2 s in [0, 30), 1 s in [30, 90): 0 and 60 falls a minute.
    value = np.array([[10], [50], [50], [10], [10], [50]], dtype=float)
    age = np.array([[1], [2], [3], [1], [1], [2]], dtype=float)
    fell = np.zeros((6, 1), dtype=bool)
    fell[2, 0] = fell[3, 0] = True
    rates, shares, early = fc.rates_by_state(value, fell, age, 1, [0.0, 30.0, 90.0], dt=1.0)
    assert rates[0] == 0.0 and rates[1] == pytest.approx(60.0) and early == 1
    assert shares == pytest.approx([2 / 3, 1 / 3])


def test_a_start_counts_in_a_span_within_half_a_frame():
    spans = [[0.55, 0.8], [1.0, 1.0]]
    half = 0.5 / 60
    assert fc.in_spans(0.55 - 0.008, spans, half) and fc.in_spans(0.8 + 0.008, spans, half)
    assert not fc.in_spans(0.55 - 0.009, spans, half) and not fc.in_spans(0.9, spans, half)
    assert fc.in_spans(1.0, spans, half) and not fc.in_spans(1.01, spans, half) and not fc.in_spans(0.5, [], half)


def test_only_the_first_episode_of_each_environment_counts():
    sf = benchmark_module("start_falls")
    done = torch.tensor([[0, 1, 0, 0], [1, 0, 0, 0], [0, 1, 0, 1], [0, 0, 0, 0]], dtype=torch.bool)
    term = torch.tensor([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], dtype=torch.bool)
    # env 0: first episode falls at t=1; env 1: times out at t=0, its second episode's fall does not count;
    # env 2: termination without an episode end is not a fall; env 3: times out
    assert sf.first_falls(done, term).tolist() == [True, False, False, False]


def test_a_fixed_start_rows_share_does_not_depend_on_the_rows_before_it():
    from ampkit.envs import make_env

    sf = benchmark_module("start_falls")

    class Noisy:  # sampled actions from the generator it is given (the script's seed), else torch's global one
        def act(self, obs, deterministic=False, generator=None):
            return (0.8 * torch.randn(obs.shape[0], 28, generator=generator),)

    env = make_env("humanoid-heading", 16, 0, threads=1)
    alone = sf.fall_share(Noisy(), env, 0, 0.5, 40, False, seed=7)
    sf.fall_share(Noisy(), env, 0, 0.2, 40, False, seed=7)
    torch.manual_seed(123)  # the global generator moved: the script's seed still decides
    assert sf.fall_share(Noisy(), env, 0, 0.5, 40, False, seed=7) == alone
    assert 0.0 < alone <= 1.0  # shaking at 0.8 of the action range, some of the 16 fall within 1.3 s


def test_open_run_overrides_reach_the_evaluation_env_only(monkeypatch):
    # a policy trained with the jump's goals within 0.5 rad, asked for any turn: --set ...goal_angle=none
    from ampkit.train.config import TrainConfig, parse_set
    from ampkit.train.recipes import make_config

    trained = make_config(
        "humanoid-multistyle", **parse_set(TrainConfig, ["env_config.styles.jump.goal_angle=-0.5,0.5"])
    )
    monkeypatch.setattr(fc, "load_run_policy", lambda run_dir: (trained, "policy", {}))
    _, policy, env = fc.open_run("runs/x", 4, 0)
    assert policy == "policy" and env.mcfg.styles[2].goal_angle == (-0.5, 0.5)
    torch.testing.assert_close(env.style_angles[2], torch.tensor([-0.5, 0.5]))
    _, _, env = fc.open_run("runs/x", 4, 0, ["env_config.styles.jump.goal_angle=none"])
    assert env.mcfg.styles[2].goal_angle is None and env.style_angles is None
    assert trained.env_config.styles[2].goal_angle == (-0.5, 0.5)  # the run's config is not changed
