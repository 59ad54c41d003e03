"""benchmarks/humanoid_multistyle.py's --without: the registered multi-style env with one style left out."""

import numpy as np
import pytest

from ampkit.train.builders import make_eval_env
from ampkit.train.recipes import make_config
from bench_modules import benchmark_module

bench = benchmark_module("humanoid_multistyle")


def test_without_leaves_one_style_out_of_the_env_and_its_command():
    cfg = make_config("humanoid-multistyle")
    cut = bench.without_style(cfg, "jump")
    ec = cut.env_config
    assert [s.name for s in ec.styles] == ["walk", "run"] and ec.clips == ("humanoid3d_walk", "humanoid3d_run")
    assert [s.speed_range for s in ec.styles] == [(0.5, 1.5), (2.5, 4.5)]  # the others keep their own speeds
    full, two = make_eval_env(cfg, 2, 0), make_eval_env(cut, 2, 0)
    assert (full.num_styles, two.num_styles) == (3, 2)
    assert two.obs_dim == full.obs_dim - 1  # one entry fewer in the one-hot command
    assert cut.amp == cfg.amp and cut.ppo == cfg.ppo  # nothing else changes


def test_without_names_the_styles_it_has():
    cfg = make_config("humanoid-multistyle")
    with pytest.raises(SystemExit, match=r"has the styles \['walk', 'run', 'jump'\]"):
        bench.without_style(cfg, "free")


def _args(*extra: str):
    import argparse

    ns = argparse.Namespace(env="humanoid-multistyle", seed=3, set=[], without=None, sweep=False, eval_only=False)
    for item in extra:
        key, _, val = item.partition("=")
        setattr(ns, key, [*ns.set, val] if key == "set" else val if key != "sweep" else True)
    return ns


def test_set_changes_the_trained_config_and_nothing_else():
    from ampkit.train.config import resolved

    base = resolved(bench.bench_config(_args()))
    cfg = bench.bench_config(_args("set=env_config.task.speed_kernel=4.0", "set=env_config.task.start_goal_spread=0.3"))
    assert (cfg.env_config.task.speed_kernel, cfg.env_config.task.start_goal_spread) == (4.0, 0.3)
    assert (base.env_config.task.speed_kernel, base.env_config.task.start_goal_spread) == (0.25, 0.5)
    assert cfg.seed == 3 and cfg.env_config.styles == base.env_config.styles and cfg.amp == base.amp
    cut = bench.bench_config(_args("set=env_config.task.speed_kernel=4.0", "without=jump"))
    assert [s.name for s in cut.env_config.styles] == ["walk", "run"] and cut.env_config.task.speed_kernel == 4.0


def test_set_is_refused_where_it_would_be_ignored():
    with pytest.raises(SystemExit, match="--set and --eval-only"):
        bench.bench_config(_args("set=ppo.gamma=0.9", "eval_only=1"))
    with pytest.raises(SystemExit, match="--without/--set and --sweep"):
        bench.bench_config(_args("set=ppo.gamma=0.9", "sweep"))


def test_switch_row_on_hand_latencies():
    # sorted [0.1, 0.2, 5.0], by nearest rank: median the 2nd (ceil(1.5)), 90th percentile the 3rd (ceil(2.7));
    # 2 of 3 within 1 s
    assert bench.switch_row("a->b", [0.1, 0.2, 5.0], 0.125) == "| a->b | 0.20 | 5.00 | 67% | 12% |"
    assert bench.switch_row("a->free", None, 0.25) == "| a->free | - | - | - | 25% |"


def test_per_style_table_has_the_rsi_reward_per_step_and_dashes_for_a_data_free_style():
    """A hand evaluation: one style with a clip, one without; 5 s RSI windows end no episode (NaN returns)."""
    nan = float("nan")
    rsi = {"task_return": nan, "episode_length": nan, "fall_rate": nan}
    ev = {
        "style_names": ["pace", "free"],
        "task_speed_ratio": 0.62,
        "per_style": [
            {"pose_error_dtw": 0.0483, "pose_error_dtw_std": 0.0022, "speed_ratio": 0.536, "cadence_ratio": 2.566,
             "fall_rate": 0.0, "falls_per_minute": 0.0, "task_speed_ratio": 0.673,
             "rsi": rsi | {"task_reward_per_step": 0.6997}},
            {"pose_error_dtw": nan, "falls_per_minute": 1.5, "task_speed_ratio": 0.543,
             "rsi": rsi | {"task_reward_per_step": 0.625}},
        ],
    }  # fmt: skip
    lines = bench.per_style_lines(ev, 16, 150)
    assert "(16 envs x 150 steps" in lines[0] and lines[0].endswith("from the clip episodes: 0.62.\n")
    assert "goals drawn as in training" in lines[0]  # no eval_goal: an evaluation from before 2026-12-24
    assert "the clip's own mean velocity" in bench.per_style_lines(ev | {"eval_goal": "clip"}, 16, 150)[0]
    assert lines[-2] == "| pace | 0.048 ± 0.002 | 0.536 | 2.57 | - | 0.00 | 0.00 | 0.67 | 0.700 |"  # no per-foot keys
    assert lines[-1] == "| free | - | - | - | - | - | 1.50 | 0.54 | 0.625 |"
    assert not any("nan" in ln for ln in lines)
    assert all(ln.count("|") == 10 for ln in lines[1:])  # header, rule and rows: 9 columns
    ev["per_style"][0] |= {"foot_cadence_ratio_min": 0.19, "foot_cadence_ratio_max": 3.3125}
    assert (
        bench.per_style_lines(ev, 16, 150)[-2]
        == "| pace | 0.048 ± 0.002 | 0.536 | 2.57 | 0.19-3.31 | 0.00 | 0.00 | 0.67 | 0.700 |"
    )
    # with the count: 1 fall in 32 envs x 300 steps at 30 Hz (5.33 env-minutes), Garwood's 5.572 / 5.33 on top
    ev["per_style"][1] |= {"falls_per_minute": 0.1875, "rsi_falls": 1, "rsi_minutes": 32 * 300 / 30 / 60}
    assert (
        bench.per_style_lines(ev, 32, 300)[-1]
        == "| free | - | - | - | - | - | 0.19 (1 in 5.3 min; up to 1.04) | 0.54 | 0.625 |"
    )


def test_distance_lines_name_the_floor_and_split_the_diagonal_by_feature_group():
    old = {"style_distance_matrix": [[97.0, 210.0, None], [300.0, 84.0, None], [70.0, 60.0, None]]}
    lines = bench.distance_lines(old, ["pace", "trot", "free"])
    assert "not raised; lower is closer" in lines[0]
    assert not any("feature group" in ln for ln in lines)  # an evaluation from before the groups: the matrix only
    groups = {"root": 41.25, "joint_rot": 20.0, "joint_vel": 14.61, "end_effectors": 0.0123}
    new = old | {
        "style_distance_std_floor": 0.05,
        "style_distance_groups_by_command": [groups, groups | {"root": 3.0}, None],
    }
    lines = bench.distance_lines(new, ["pace", "trot", "free"])
    assert "raised to at least 0.05 (rad, m, m/s, rad/s)" in lines[0]
    assert lines[-5] == "| style | root | joint_rot | joint_vel | end_effectors |"
    assert lines[-2:] == ["| trot | 3 | 20 | 14.6 | 0.0123 |", "| free | - | - | - | - |"]
    assert lines[-3] == "| pace | 41.2 | 20 | 14.6 | 0.0123 |"


def test_the_physics_limit_measures_the_clips_the_run_trains_on():
    from ampkit.train.config import TrainConfig, parse_set

    assert bench.run_clips(make_config("quadruped-gaits")) == ("dog_pace_planted", "dog_trot_planted")
    over = parse_set(TrainConfig, ["env_config.styles.pace.clips=runs/planted/dog_pace.npz"])
    want = ("runs/planted/dog_pace.npz", "dog_trot_planted")
    assert bench.run_clips(make_config("quadruped-gaits", **over)) == want


def test_held_goals_ask_for_the_ends_and_middle_of_each_styles_speeds_and_get_their_own_table():
    from ampkit.train.rollout import held_speeds

    cfg = make_config("quadruped-gaits")
    got = [held_speeds(cfg, s) for s in range(3)]
    np.testing.assert_allclose(got, [(0.61, 0.84, 1.07), (1.12, 1.395, 1.67), (0.3, 0.65, 1.0)], rtol=0, atol=1e-12)
    nan = float("nan")
    row = {"pose_error_dtw": nan, "falls_per_minute": 0.0, "task_speed_ratio": 0.79,
           "rsi": {"task_reward_per_step": 0.857}, "held_speeds": [0.3, 0.65, 1.0],
           "held_speed_ratio_by_speed": [1.12, 0.951, 0.8], "held_speed_ratio": 0.957, "held_speed_ratio_std": 0.16,
           "held_direction_error_deg": 12.4, "held_fall_rate": 0.0}  # fmt: skip
    ev = {"style_names": ["free"], "task_speed_ratio": 0.9, "per_style": [row]}
    lines = bench.per_style_lines(ev, 16, 150)
    assert lines[-1] == "| free | 0.30 / 0.65 / 1.00 | 1.120 / 0.951 / 0.800 | 0.957 ± 0.160 | 12 | 0.00 |"
    assert "12 deterministic 6 s episodes per style" in lines[-4]
    assert lines[-5] == "| free | - | - | - | - | - | 0.00 | 0.79 | 0.857 |"  # the per-style table stays as it was
    row |= {"held_sampled_ratio_by_speed": [1.05, 0.99, 0.93], "held_sampled_fall_rate": 0.25}
    lines = bench.per_style_lines(ev, 16, 150)
    assert lines[-4:] == ["\nThe same episodes with the policy's sampled actions, as in training (every other number "
                          "here is the mean action's):\n", "| style | speed ratio per target, sampled | falls |",
                          "|---|---|---:|", "| free | 1.050 / 0.990 / 0.930 | 0.25 |"]  # fmt: skip


def test_rsi_falls_counts_the_falls_and_the_minutes_watched():
    # 3 falls in 32 envs x 300 steps at 30 Hz: 3 / 9600 a step, 5.33 env-minutes, 0.5625 a minute
    got = bench.rsi_falls({"terminations_per_step": 3 / 9600}, 32, 300, 1 / 30)
    assert got["rsi_falls"] == 3 and got["rsi_minutes"] == pytest.approx(16 / 3)
    assert got["falls_per_minute"] == pytest.approx(3 / (16 / 3))
