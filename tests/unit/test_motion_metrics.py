"""Travel, tempo and plausibility metrics against hand-worked numbers (ampkit.eval.motion_metrics)."""

import numpy as np
import pytest
import torch
from scipy.stats import mannwhitneyu

from ampkit.eval import motion_metrics as M
from ampkit.eval.metrics import roc_auc, style_distance, style_distance_floor


def test_travel_speed_is_net_horizontal_travel_per_second():
    t = np.arange(11) * 0.1  # 1 s
    walk = np.stack((3.0 * t, 4.0 * t, 0.9 + 0.05 * np.sin(9 * t)), axis=-1)  # 5 m/s in the plane, bobbing
    assert M.travel_speed(walk, 0.1) == pytest.approx(5.0, rel=1e-12)
    circle = np.stack((np.cos(2 * np.pi * t), np.sin(2 * np.pi * t), np.zeros(11)), axis=-1)
    assert M.travel_speed(circle, 0.1) == pytest.approx(0.0, abs=1e-12)  # net travel, not path length


def test_facing_travel_speed_is_negative_for_travel_against_the_facing():
    t = np.arange(11) * 0.1
    back = np.stack((-3.0 * t, 0.0 * t, 0.9 + 0.0 * t), axis=-1)  # 3 m/s towards -x
    assert M.facing_travel_speed(back, np.zeros(11), 0.1) == pytest.approx(-3.0, rel=1e-12)  # facing +x: backwards
    assert M.facing_travel_speed(back, np.full(11, np.pi), 0.1) == pytest.approx(3.0, rel=1e-12)  # facing -x
    side = np.stack((0.0 * t, 3.0 * t, 0.9 + 0.0 * t), axis=-1)  # sideways, a little ahead: forwards
    assert M.facing_travel_speed(side, np.full(11, 1.5), 0.1) == pytest.approx(3.0, rel=1e-12)
    spin = np.linspace(0.0, 2 * np.pi, 11)[:-1]  # a full turn (ten frames): no mean facing, the magnitude
    assert M.facing_travel_speed(back[:10], spin, 0.1) == pytest.approx(3.0, rel=1e-12)


def test_foot_contacts_hysteresis_and_touchdowns():
    h = np.array([[0.0], [0.3], [0.6], [0.4], [0.2], [0.35], [0.7], [0.1]])  # land < 0.25, lift > 0.5
    c = M.foot_contacts(h, np.array([0.25]), np.array([0.5]))
    # on, on (0.3 <= 0.5), off (0.6), off (0.4 not < 0.25), on (0.2), on (0.35 <= 0.5), off, on
    assert c[:, 0].tolist() == [True, True, False, False, True, True, False, True]
    assert M.touchdown_rate(c, 0.5) == pytest.approx(2 / (7 * 0.5))  # two strikes in 3.5 s
    # per foot: this foot beside one that lands once and one that never does (strikes over 3.5 s each)
    two = np.stack((c[:, 0], [False] * 7 + [True], [True] * 8), axis=1)
    np.testing.assert_allclose(M.touchdown_rates(two, 0.5), [2 / 3.5, 1 / 3.5, 0.0])


def test_contact_thresholds_from_reference_percentiles():
    h = np.linspace(0.0, 1.0, 101)[:, None] * np.array([[1.0, 2.0]])
    land, lift = M.contact_thresholds(h, 0.25, 0.5)
    np.testing.assert_allclose(land, [0.02 + 0.25 * 0.96, 2 * (0.02 + 0.25 * 0.96)], rtol=1e-12)
    np.testing.assert_allclose(lift, [0.02 + 0.5 * 0.96, 2 * (0.02 + 0.5 * 0.96)], rtol=1e-12)


def test_foot_skate_counts_only_planted_steps():
    pos = np.zeros((4, 1, 3))
    pos[:, 0, 0] = [0.0, 0.1, 0.3, 0.3]  # moves 0.1 then 0.2 then 0 m per 0.1 s
    contact = np.array([[True], [True], [False], [True]])
    assert M.foot_skate(pos, contact, 0.1) == pytest.approx(1.0)  # only step 0->1 is planted at both ends
    assert np.isnan(M.foot_skate(pos, np.zeros((4, 1), dtype=bool), 0.1))


def test_penetration_and_jerk():
    assert M.penetration([[0.01, -0.02], [-0.04, 0.0]]) == pytest.approx((0.02 + 0.04) / 4)
    t = np.arange(8) * 0.1
    x = np.zeros((8, 2, 3))
    x[:, :, 2] = (t**3)[:, None]  # d3/dt3 of t^3 is 6
    assert M.jerk(x, 0.1) == pytest.approx(6.0, rel=1e-9)


def test_box_lowest_corner():
    s = np.sqrt(0.5)
    rot = np.array([[1, 0, 0], [0, s, -s], [0, s, s]])  # 45 deg about x
    z = M.box_lowest_z(np.array([0.0, 0.0, 1.0]), rot, np.array([0.3, 0.1, 0.2]))
    assert z == pytest.approx(1.0 - s * (0.1 + 0.2))


def test_roc_auc_equals_mann_whitney():
    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(200, generator=g) + 0.7, torch.randn(300, generator=g)
    a[:10] = b[:10]  # some ties
    u = mannwhitneyu(a.numpy(), b.numpy()).statistic
    assert roc_auc(a, b) == pytest.approx(u / (200 * 300), rel=1e-12)
    assert roc_auc(torch.ones(5), torch.zeros(5)) == 1.0 and roc_auc(torch.ones(3), torch.ones(4)) == 0.5


def test_style_distance_leaves_out_constant_features_and_floors_spread():
    g = torch.Generator().manual_seed(0)
    ref = torch.randn(4000, 3, generator=g) * torch.tensor([1.0, 0.01, 0.0])  # feature 2 never varies
    pol = ref.clone()
    pol[:, 2] += 0.1 * torch.randn(4000, generator=g)  # noise where the reference is constant: left out
    assert style_distance(pol, ref) == pytest.approx(0.0, abs=1e-9)
    shifted = ref + torch.tensor([0.0, 0.1, 0.0])
    assert style_distance(shifted, ref) == pytest.approx(100.0, rel=0.02)  # 0.1 / 0.01 std: 10 sd, squared
    assert style_distance(shifted, ref, floor=0.05) == pytest.approx(4.0, rel=0.02)  # 0.1 / 0.05: 2 sd
    floor = style_distance_floor(torch.randn(4000, 3, generator=g), 2000, g)
    assert 0.0 < floor < 0.02  # two halves of one Gaussian sample: a few 1e-3


def test_a_foot_that_barely_swings_does_not_step():
    t = np.arange(61) / 30.0
    h = np.stack((0.05 + 0.1 * (1 - np.cos(2 * np.pi * t)) / 2, 0.05 + 0.005 * np.sin(2 * np.pi * t)), axis=-1)
    land, lift = M.contact_thresholds(h, min_swing=0.02)
    assert np.isfinite(land[0]) and land[1] == -np.inf and lift[1] == np.inf
    c = M.foot_contacts(h, land, lift)
    assert M.touchdown_rate(c[:, 1:], 1 / 30) == 0.0  # the 1 cm foot never lands or lifts
    assert M.touchdown_rate(c[:, :1], 1 / 30) == pytest.approx(2 / 2.0, abs=0.51)  # one strike a second
    lo, hi = M.foot_swing(h)
    np.testing.assert_allclose(hi - lo, np.percentile(h, 98, 0) - np.percentile(h, 2, 0))
