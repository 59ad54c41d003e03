"""Adaptive reference-state starts: the smoothing kernel, the mixture, the moving average and the draw."""

import pytest
import torch

from ampkit.envs.adaptive_starts import AdaptiveStartConfig, AdaptiveStarts, smoothed_weights
from ampkit.errors import ConfigError


def test_kernel_looks_ahead_and_wraps_only_looping_clips():
    rates = torch.tensor([[0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0]], dtype=torch.float64)
    valid = torch.ones(2, 4, dtype=torch.bool)
    w = smoothed_weights(rates, valid, torch.tensor([False, True]), 0.5, 2)
    # clip 0 (no loop): bin 2's rate reaches bins 1 (0.5) and 0 (0.25); clip 1 wraps: bin 0 reaches 3 and 2
    torch.testing.assert_close(w, torch.tensor([[0.25, 0.5, 1.0, 0.0], [1.0, 0.0, 0.25, 0.5]], dtype=torch.float64))
    # a clip with 2 of the 4 bins: its looping kernel wraps at its own end, the padding stays 0
    short = smoothed_weights(
        torch.tensor([[0.0, 1.0, 0.0, 0.0]], dtype=torch.float64),
        torch.tensor([[True, True, False, False]]),
        torch.tensor([True]),
        0.5,
        1,
    )
    torch.testing.assert_close(short, torch.tensor([[0.5, 1.0, 0.0, 0.0]], dtype=torch.float64))


def _starts(**kw):
    cfg = AdaptiveStartConfig(**{"bin_seconds": 0.1, "lookback_bins": 0, **kw})
    return AdaptiveStarts(torch.tensor([0.35, 0.2], dtype=torch.float64), torch.tensor([False, False]), cfg)


def test_probabilities_mix_time_share_and_fall_rates():
    s = _starts(uniform=0.5)
    # 0.35 s in bins of 0.1 s: 4 bins, the last one half as wide
    assert s.num_bins.tolist() == [4, 2]
    p0 = torch.tensor([2, 2, 2, 1], dtype=torch.float64) / 7
    torch.testing.assert_close(s.probabilities()[0], p0)  # no falls yet: by time alone
    s.rates[0, 2] = 0.4
    torch.testing.assert_close(s.probabilities()[0], 0.5 * p0 + 0.5 * torch.tensor([0, 0, 1.0, 0], dtype=torch.float64))
    torch.testing.assert_close(s.probabilities()[1], torch.tensor([0.5, 0.5, 0, 0], dtype=torch.float64))


def test_record_moves_each_started_bin_towards_its_fall_rate():
    s = _starts(decay=0.9)
    clips = torch.tensor([0, 0, 0, 0, 1, 0])
    starts = torch.tensor([0.21, 0.25, 0.29, 0.20, 0.05, 0.35], dtype=torch.float64)  # 0.35: the clip's end
    fell = torch.tensor([True, True, False, True, True, False])
    s.record(clips, starts, fell)
    want = torch.zeros(2, 4, dtype=torch.float64)
    want[0, 2] = 0.1 * 0.75  # 3 of 4 fell in bin 2
    want[1, 0] = 0.1 * 1.0
    want[0, 3] = 0.0  # ended without a fall
    torch.testing.assert_close(s.rates, want)
    s.record(clips[:2], starts[:2], torch.tensor([False, False]))
    want[0, 2] = 0.9 * 0.075
    torch.testing.assert_close(s.rates, want)
    s.record(clips[:0], starts[:0], fell[:0])  # nothing ended: nothing moves
    torch.testing.assert_close(s.rates, want)


def test_draws_follow_the_probabilities_inside_the_clip():
    s = _starts(uniform=0.2)
    s.rates[0, 1] = 0.6
    s.rates[0, 3] = 0.2
    n = 100_000
    t = s.sample_times(torch.zeros(n, dtype=torch.long), torch.Generator().manual_seed(0))
    assert t.dtype == torch.float64 and float(t.min()) >= 0.0 and float(t.max()) < 0.35
    freq = torch.bincount(s.bins(torch.zeros(n, dtype=torch.long), t), minlength=4).double() / n
    p = s.probabilities()[0]
    # rates times time shares: [0, 0.6 * 2/7, 0, 0.2 * 1/7] -> by fall [0, 6/7, 0, 1/7]
    # p = 0.2 * [2,2,2,1]/7 + 0.8 * [0, 6/7, 0, 1/7]; binomial sd <= 0.0016 at n = 1e5
    torch.testing.assert_close(p, torch.tensor([0.4, 5.2, 0.4, 1.0], dtype=torch.float64) / 7)
    assert float((freq - p).abs().max()) < 0.007
    inside = t[(t >= 0.1) & (t < 0.2)]  # uniform within a bin: mean at its centre
    assert abs(float(inside.mean()) - 0.15) < 0.001


@pytest.mark.parametrize("loop", [True, False])
@pytest.mark.parametrize("uniform", [0.0, 0.3])
def test_equal_fall_rates_everywhere_give_uniform_starts(uniform, loop):
    # the cartwheel's 2.7166 s in 28 bins: the last is 0.0166 s, 0.61% of the clip (it drew 2.7-3.6% before);
    # without a loop the last bins look ahead over fewer bins (the last drew 0.07 of a 10-bin clip, not 0.1)
    s = AdaptiveStarts(torch.tensor([2.716558], dtype=torch.float64), torch.tensor([loop]),
                       AdaptiveStartConfig(uniform=uniform))  # fmt: skip
    s.rates[s.valid] = 0.5
    p = s.probabilities()[0]
    torch.testing.assert_close(p, s.uniform[0])
    assert float(p[-1]) == pytest.approx(0.016558 / 2.716558, rel=1e-5)


def test_state_round_trip_and_errors():
    s = _starts()
    s.rates[0, 1] = 0.3
    t = _starts()
    t.load_state_dict(s.state_dict())
    torch.testing.assert_close(t.rates, s.rates)
    other = AdaptiveStarts(torch.tensor([1.0]), torch.tensor([True]), AdaptiveStartConfig())
    with pytest.raises(ConfigError, match="bin_seconds"):
        other.load_state_dict(s.state_dict())
    for bad in ({"bin_seconds": 0.0}, {"uniform": 1.5}, {"decay": 1.0}, {"lookback": -0.1}):
        with pytest.raises(ConfigError, match="adaptive_starts"):
            AdaptiveStartConfig(**bad)


def test_a_non_looping_clips_last_bins_average_the_rates_they_look_ahead_over():
    s = AdaptiveStarts(torch.tensor([0.4], dtype=torch.float64), torch.tensor([False]),
                       AdaptiveStartConfig(bin_seconds=0.1, uniform=0.0, lookback=0.5, lookback_bins=2))  # fmt: skip
    s.rates[0, 3] = 1.0
    # sums [0, 0.25, 0.5, 1] over kernel masses inside the clip [1.75, 1.75, 1.5, 1] = [0, 1/7, 1/3, 1]
    torch.testing.assert_close(s.probabilities()[0], torch.tensor([0.0, 3.0, 7.0, 21.0], dtype=torch.float64) / 31)
