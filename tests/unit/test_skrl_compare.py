"""The skrl comparison's run order and summary (benchmarks/skrl_compare.py), on hand numbers."""

import dataclasses
import math

import pytest

from bench_modules import benchmark_module

sc = benchmark_module("skrl_compare")


def test_schedule_reverses_every_other_round():
    assert sc.schedule(["ampkit", "skrl"], 3) == [
        (0, "ampkit"),
        (0, "skrl"),
        (1, "skrl"),
        (1, "ampkit"),
        (2, "ampkit"),
        (2, "skrl"),
    ]
    assert sc.schedule(["skrl"], 2) == [(0, "skrl"), (1, "skrl")]
    assert [n for _, n in sc.schedule(["ampkit", "skrl", "baseline"], 2)] == [
        "ampkit", "skrl", "baseline", "baseline", "skrl", "ampkit",
    ]  # fmt: skip


def run(trainer: str, position: int, rate: float) -> dict:
    return {"trainer": trainer, "position": position, "env_steps_per_s": rate}


def test_summary_means_spread_ratio_and_positions():
    runs = [run("ampkit", 0, 2000), run("skrl", 1, 1500), run("skrl", 0, 2100), run("ampkit", 1, 1600)]
    s = sc.summarise(runs)
    assert s["trainers"]["ampkit"]["mean"] == pytest.approx(1800)
    assert s["trainers"]["skrl"]["mean"] == pytest.approx(1800)
    # sample sd of {2000, 1600}: |2000 - 1600| / sqrt(2)
    assert s["trainers"]["ampkit"]["sd"] == pytest.approx(400 / math.sqrt(2))
    assert s["ratios"] == {"ampkit/skrl": pytest.approx(1.0)}
    assert s["by_position"] == {"ampkit|0": 2000, "ampkit|1": 1600, "skrl|1": 1500, "skrl|0": 2100}


def test_summary_three_trainers_ratios_against_ampkit():
    runs = [run("ampkit", 0, 2000), run("skrl", 1, 1600), run("baseline", 2, 800)]
    runs += [run("baseline", 0, 1000), run("skrl", 1, 1400), run("ampkit", 2, 2200)]
    s = sc.summarise(runs)
    assert s["ratios"] == {"ampkit/skrl": pytest.approx(2100 / 1500), "ampkit/baseline": pytest.approx(2100 / 900)}
    assert s["by_position"]["skrl|1"] == pytest.approx(1500)
    assert s["by_position"]["baseline|0"] == 1000 and s["by_position"]["baseline|2"] == 800


def test_summary_single_trainer_has_no_ratio():
    s = sc.summarise([run("ampkit", 0, 900)])
    assert s["trainers"]["ampkit"] == {"runs": 1, "mean": 900, "sd": 0.0}
    assert s["ratios"] == {}


def test_report_lists_every_run_and_the_ratios():
    import argparse

    args = argparse.Namespace(minutes=4.0, repeats=2, trainers=["ampkit", "baseline"], baseline_rev="55dada0")
    settings = dict(num_envs=256, rollout_steps=16, hidden=[256, 128], epochs=4, minibatches=4, lr=1e-4)
    meta = {"date": "d", "command": "c", "cpu": "cpu", "uptime_before": "u0", "uptime_after": "u1"}
    meta["settings"] = {**settings, "threads": 1, "physics_threads": 2}
    stats = dict(setup_s=1.0, train_s=240.0, iterations=100, env_steps=409_600, load1_before=0.5, load1_after=1.5)
    stats.update(episode_length_last_iteration=None, episode_length_last_10_iterations=50.0)
    runs = [{"round": k // 2, "trainer": n, **run(n, p, r), **stats} for k, (n, p, r) in enumerate(
        [("ampkit", 0, 2000), ("baseline", 1, 1000), ("baseline", 0, 1000), ("ampkit", 1, 2000)]
    )]  # fmt: skip
    text = "\n".join(sc.report(args, meta, runs, sc.summarise(runs)))
    assert text.count("| ampkit Trainer at 55dada0 |") == 3  # two runs and the summary row
    assert "ampkit Trainer / ampkit Trainer at 55dada0: **2.00**" in text
    assert "| 4 | 2 | ampkit Trainer | 1.0 | 240.0 | 100 | 409,600 | 2000 | - | 50.0 | 0.50 -> 1.50 |" in text


def test_summary_with_ranks_gives_its_ratio_to_every_other_trainer_once():
    runs = [run("ampkit", 0, 2000), run("ranks", 1, 2600), run("baseline", 2, 1600)]
    runs += [run("baseline", 0, 1400), run("ranks", 1, 2400), run("ampkit", 2, 2000)]
    s = sc.summarise(runs)
    assert s["ratios"] == {
        "ranks/ampkit": pytest.approx(2500 / 2000),
        "ranks/baseline": pytest.approx(2500 / 1500),
        "ampkit/baseline": pytest.approx(2000 / 1500),
    }
    assert sc.schedule(["ampkit", "ranks", "baseline"], 2)[3:] == [(1, "baseline"), (1, "ranks"), (1, "ampkit")]


def test_split_for_ranks_halves_the_envs_and_gives_each_rank_one_core():
    from ampkit.train.recipes import make_config

    cr = benchmark_module("compare_runners")
    cfg = make_config("humanoid-imitate", seed=0)
    assert cfg.num_envs == 256 and cfg.update_threads == 2
    half = cr.split_for_ranks(cfg, 2)
    assert half.num_envs == 128 and half.update_threads == 1 and half.env_config.threads == 1
    # the replay buffer (50,000 windows) and reference bank (32,768) split too: together they hold one process's
    assert (half.amp.replay_capacity, half.amp.reference_bank) == (25_000, 16_384)
    # everything else as the recipe: the same rollout length, networks and schedule on half the envs a rank
    rest = dataclasses.replace(half.amp, replay_capacity=50_000, reference_bank=32_768)
    assert (half.rollout_steps, half.ppo, rest) == (cfg.rollout_steps, cfg.ppo, cfg.amp)
    with pytest.raises(ValueError, match="num_envs 256 does not split into 3 equal ranks"):
        cr.split_for_ranks(cfg, 3)
