"""benchmarks/feature_gaps.py: per-feature AUC, shift and spread ratio against numbers worked out by hand."""

import numpy as np

from bench_modules import benchmark_module


def _bench():
    return benchmark_module("feature_gaps")


def test_feature_auc_counts_the_pairs_the_policy_wins():
    fg = _bench()
    p = np.array([[1.0, 5.0], [2.0, 5.0], [3.0, 5.0]])
    r = np.array([[0.0, 5.0], [0.5, 5.0], [2.5, 5.0]])
    # column 0: 1 beats 0 and 0.5, 2 beats 0 and 0.5, 3 beats all three: 7 of 9; column 1: all ties, 1/2 each
    np.testing.assert_allclose(fg.feature_auc(p, r), [7 / 9, 0.5], atol=1e-12)
    np.testing.assert_allclose(fg.feature_auc(r, p), [2 / 9, 0.5], atol=1e-12)


def test_feature_gaps_shift_by_the_floored_reference_spread_and_skip_constants():
    fg = _bench()
    r = np.array([[0.0, 1.0, 7.0], [2.0, 1.02, 7.0]])  # spreads (population) 1.0, 0.01, 0
    p = np.array([[3.0, 1.0, 9.0], [5.0, 1.06, 9.0]])  # spreads 1.0, 0.03
    g = fg.feature_gaps(p, r)
    assert g["index"].tolist() == [0, 1]  # the constant third feature is left out
    # means differ by 3.0 and 0.02: over spreads 1.0 and max(0.01, 0.05) = 0.05
    np.testing.assert_allclose(g["shift"], [3.0, 0.4], atol=1e-12)
    np.testing.assert_allclose(g["spread_ratio"], [1.0, 3.0], atol=1e-9)
    np.testing.assert_allclose(g["auc"], [1.0, 0.625], atol=1e-12)  # 1.06 beats both, 1.0 ties 1.0: 2.5 of 4
