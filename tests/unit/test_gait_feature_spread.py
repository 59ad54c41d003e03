"""benchmarks/gait_feature_spread.py: feature names and the per-group spread table, on hand-built windows."""

import pytest
import torch

from bench_modules import benchmark_module

spread = benchmark_module("gait_feature_spread")


def test_feature_names_follow_the_window_layout():
    # 15 features a frame: 13 root, then a group of 2; two frames
    groups = {"root": torch.tensor([*range(13), *range(15, 28)]), "joint_vel": torch.tensor([13, 14, 28, 29])}
    assert spread.feature_name(0, 15, groups) == "height (frame t-0)"
    assert spread.feature_name(6, 15, groups) == "rot6d[5] (frame t-0)"
    assert spread.feature_name(15 + 12, 15, groups) == "ang_vel.z (frame t-1)"
    assert spread.feature_name(14, 15, groups) == "joint_vel[1] (frame t-0)"
    assert spread.feature_name(28, 15, groups) == "joint_vel[0] (frame t-1)"


def test_spread_rows_count_kept_and_low_spread_features_per_group():
    g = torch.Generator().manual_seed(0)
    stds = torch.tensor([0.0, 0.001, 0.02, 1.0, 0.3], dtype=torch.float64)  # a constant, two below 0.05, two above
    ref = torch.randn(20000, 5, generator=g, dtype=torch.float64) * stds
    groups = {"a": torch.tensor([0, 1, 2]), "b": torch.tensor([3, 4])}
    rows = spread.spread_rows(ref, groups, 13, 0.05)
    assert [(r["group"], r["kept"], r["below"]) for r in rows] == [("a", 2, 2), ("b", 2, 0)]
    assert rows[0]["min_std"] == pytest.approx(0.001, rel=0.02) and rows[0]["min_name"] == "rot6d[0] (frame t-0)"
    assert rows[1]["min_std"] == pytest.approx(0.3, rel=0.02) and rows[1]["min_name"] == "rot6d[3] (frame t-0)"
