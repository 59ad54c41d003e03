"""benchmarks/pd_playback.py: the summary on hand-built tensors, and a clip the Laikago's servos can follow."""

import pytest
import torch

from ampkit.envs import make_env
from bench_modules import benchmark_module

pb = benchmark_module("pd_playback")


def test_summary_counts_the_fallen_and_averages_over_the_rest():
    run = {  # 2 steps x 3 environments; the third falls at step 2
        "fallen": torch.tensor([[False, False, False], [False, False, True]]),
        "travel": torch.tensor([[0.1, 0.2, 0.3], [0.4, 0.6, 9.0]], dtype=torch.float64),
        "ref_travel": torch.tensor([[0.1, 0.1, 0.1], [0.5, 0.5, 0.5]], dtype=torch.float64),
        "joint_error": torch.tensor([[0.01, 0.03, 0.5], [0.02, 0.04, 0.9]], dtype=torch.float64),
    }
    s = pb.summary(run, 2)
    assert s["fallen"] == pytest.approx(1 / 3)
    assert s["travel_ratio"] == pytest.approx((0.4 + 0.6) / (0.5 + 0.5))  # the fallen one left out
    assert s["joint_error"] == pytest.approx((0.01 + 0.03 + 0.02 + 0.04) / 4)
    assert pb.summary(run, 1) == pytest.approx({"fallen": 0.0, "travel_ratio": 1.0 / 0.3 * 0.6, "joint_error": 0.18})


def test_the_laikago_servos_play_laikago_walk_back_at_its_pace_for_half_a_second():
    env = make_env("quadruped-imitate", 8, 0, threads=1, clips=("laikago_walk",), early_termination=(False,),
                   rsi_prob=1.0)  # fmt: skip
    times = torch.arange(8, dtype=torch.float64) * (float(env.lib.clip_duration[0]) / 8)
    run = pb.playback(env, times, round(0.5 / env.dt), 0)
    s = pb.summary(run, round(0.5 / env.dt))
    # measured with 32 phases: no falls, travel ratio 1.03, joint error 0.018 rad
    assert s["fallen"] == 0.0 and s["travel_ratio"] == pytest.approx(1.0, abs=0.1) and s["joint_error"] < 0.03
