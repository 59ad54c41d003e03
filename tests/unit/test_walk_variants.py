"""benchmarks/walk_variants.py: run order, --set arguments and the over-seeds table, against hand-built rows."""

import math

from bench_modules import benchmark_module

wv = benchmark_module("walk_variants")


def test_the_order_alternates_within_each_seed():
    assert wv.run_order(["a", "b"], [0, 1, 2]) == [("a", 0), ("b", 0), ("b", 1), ("a", 1), ("a", 2), ("b", 2)]


def test_variant_overrides_become_set_arguments_the_trainer_parses():
    from ampkit.train.config import TrainConfig, parse_set

    args = wv.set_args({"bf16_updates": True, "ppo.actor_hidden": (1024, 512), "update_threads": None,
                        "device": "cpu"})  # fmt: skip
    assert args == ["--set", "bf16_updates=true", "--set", "ppo.actor_hidden=1024,512", "--set",
                    "update_threads=none", "--set", "device=cpu"]  # fmt: skip
    parsed = parse_set(TrainConfig, args[1::2])
    assert parsed == {"bf16_updates": True, "ppo.actor_hidden": (1024, 512), "update_threads": None, "device": "cpu"}


def _row(minutes, steps, pose, speed, falls):
    return {"minutes": minutes, "steps": steps, "pose_error_dtw": pose, "speed_ratio": speed, "fall_rate": falls}


def test_first_evaluation_without_falls():
    rows = [_row(2.5, 100, 0.4, 0.2, 1.0), _row(5, 200, 0.1, 1.1, 0.0), _row(7.5, 300, 0.05, 1.0, 0.0)]
    assert wv.first_without_falls(rows) == (200.0, 5.0)
    assert all(math.isnan(x) for x in wv.first_without_falls(rows[:1]))


def test_rows_give_mean_and_sample_sd_over_seeds():
    a = [_row(2.5, 1.0e6, 0.4, 0.2, 1.0), _row(5, 2.0e6, 0.1, 1.0, 0.0)]
    b = [_row(2.5, 3.0e6, 0.6, 0.4, 1.0), _row(5, 4.0e6, 0.3, 1.2, 0.5)]
    rows = wv.variant_rows("x", [a, b])
    # millions of steps at the first evaluation: mean 2, sd sqrt(((1 - 2)^2 + (3 - 2)^2) / 1) = 1.414
    assert rows[0] == "| x | 2 | 2.5 ± 0 | 2 ± 1.4 | 0.5 ± 0.14 | 0.3 ± 0.14 | 1 ± 0 |"
    # the first evaluation without falls: seed a at 5 min / 2M steps, seed b never
    assert rows[-1] == "| x: first without falls | 1 of 2 | 5 | 2 | | | |"
