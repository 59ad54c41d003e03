"""Per-style training read at its first, middle and last tenth, against hand-worked means."""

import math

import numpy as np

from ampkit.eval.style_tenths import style_tenths, style_tenths_lines, tenths


def test_tenths_of_twenty_entries_and_nan_handling():
    x = np.arange(20.0)  # tenths of 2 entries: [0, 1], [9, 10] (starts at (20 - 2) // 2 = 9), [18, 19]
    assert tenths(x) == (0.5, 9.5, 18.5)
    assert tenths(np.arange(5.0)) == (0.0, 2.0, 4.0)  # fewer than 10: one entry each, the middle at (5 - 1) // 2
    y = x.copy()
    y[:2] = np.nan
    y[18] = np.nan
    first, middle, last = tenths(y)
    assert math.isnan(first) and (middle, last) == (9.5, 19.0)  # a tenth with no finite entry is NaN
    assert all(math.isnan(v) for v in tenths(np.array([])))


def _log() -> dict[str, np.ndarray]:
    steps = np.arange(1, 21) * 100.0
    target = np.full(20, 2.0)
    target[18:] = 1.0
    return {
        "step": steps,
        "disc/style0/acc_fake": np.arange(20.0) / 20,  # 0.025, 0.475, 0.925
        "reward/style0": np.full(20, 0.4),
        "task/walk/speed_along": np.ones(20),
        "task/walk/target_speed": target,  # ratio 0.5, 0.5, 1.0
        "task/free/speed_along": np.full(20, 0.3),
        "task/free/target_speed": np.full(20, 0.6),
        "reward/style1": np.zeros(20),  # a data-free style: no discriminator, no reward
    }


def test_style_tenths_per_style_by_hand():
    t = style_tenths(_log(), ["walk", "free"])
    assert t["walk"]["disc_acc_policy"] == (0.025, 0.475, 0.925)
    assert t["walk"]["style_reward"] == (0.4, 0.4, 0.4)
    assert t["walk"]["speed_ratio"] == (0.5, 0.5, 1.0)
    assert all(math.isnan(v) for v in t["free"]["disc_acc_policy"])
    assert t["free"]["style_reward"] == (0.0, 0.0, 0.0) and t["free"]["speed_ratio"] == (0.5, 0.5, 0.5)


def test_one_style_reads_the_unindexed_keys_and_the_table_shows_missing_as_a_dash():
    log = {"step": np.arange(10.0), "disc/acc_fake": np.full(10, 0.9), "reward/style": np.full(10, 0.25)}
    lines = style_tenths_lines(log, ["walk"])
    assert lines[-1] == "| walk | 0.9 / 0.9 / 0.9 | 0.25 / 0.25 / 0.25 | - / - / - |"
    assert style_tenths_lines(_log(), ["walk", "free"])[2:] == [
        "| walk | 0.025 / 0.475 / 0.925 | 0.4 / 0.4 / 0.4 | 0.5 / 0.5 / 1 |",
        "| free | - / - / - | 0 / 0 / 0 | 0.5 / 0.5 / 0.5 |",
    ]
