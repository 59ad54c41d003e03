"""benchmarks/trainer_speed.py's table on hand times: each variant's env-steps/s from its own steps per iteration."""

from bench_modules import benchmark_module

speed = benchmark_module("trainer_speed")


def test_a_variant_with_16x_the_envs_is_rated_by_its_own_steps():
    # recipe: 4096 env steps an iteration in 1 s and 2 s -> 8192 / 3 = 2731 env-steps/s; paper-size: 65536
    # in 4 s and 4 s -> 16384/s, 6.000x over 3 s for 8192 steps. Per iteration: 16384/4096 = 4, 16384/2048 = 8,
    # median 6.000. Timed as iterations (4 s against 1.5 s) it would read 0.375x.
    times = {"recipe": [1.0, 2.0], "paper-size": [4.0, 4.0]}
    rows = speed.table_rows(times, {"recipe": 4096, "paper-size": 65536}, "recipe")
    assert rows[0] == "| recipe | `none` | 4096 | 2731 | 1.50 | 1.000 | 1.000 |"
    assert rows[1].startswith("| paper-size | `{'num_envs': 4096, ")
    assert rows[1].endswith("| 65536 | 16384 | 4.00 | 6.000 | 6.000 |")
