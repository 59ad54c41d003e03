"""ampkit.eval.stance: the planted feet's drift and the root correction that removes it, on a hand-built gait."""

import numpy as np
import pytest

from ampkit.eval.stance import planted_root, stance_drift


def _gait():
    """1 m/s along +x at 60 Hz, 120 frames. Foot 0 is planted (z = 0) in even 10-frame blocks and drifts
    forward at 0.2 m/s then, swinging at z = 0.1 otherwise; foot 1 is planted in the odd blocks and stays put."""
    t = np.arange(120) / 60
    root = np.stack((t, np.zeros_like(t), np.full_like(t, 0.5)), axis=1)
    block = (np.arange(120) // 10) % 2
    feet = np.zeros((120, 2, 3))
    feet[:, 0, 0] = 0.2 * t
    feet[:, 0, 2] = np.where(block == 0, 0.0, 0.1)
    feet[:, 1, 0] = np.floor(t * 3) / 3  # moves only between its stances (jumps at block edges)
    feet[:, 1, 2] = np.where(block == 1, 0.0, 0.1)
    return root, feet


def test_stance_drift_on_a_hand_built_gait():
    root, feet = _gait()
    d = stance_drift(feet, root, 1 / 60, 0.25)
    assert d["root_speed"] == pytest.approx(1.0)
    # steps with both ends planted: 9 of each 10-frame block, every block: 108 of 119 steps
    assert d["planted_share"] == pytest.approx(108 / 119)
    # half of those steps have foot 0 planted (0.2 m/s), half foot 1 (0 m/s): mean 0.1
    assert d["foot_speed"] == pytest.approx(0.1) and d["implied_ratio"] == pytest.approx(0.9)


def test_planted_root_stops_the_drift_and_keeps_the_rest():
    root, feet = _gait()
    off = planted_root(feet, 1 / 60, 0.25)
    assert off.shape == (120, 2) and np.all(off[0] == 0.0) and np.allclose(off[:, 1], 0.0)
    # 54 steps of foot 0's drift (0.2 m/s for 1/60 s each) are taken out by the last frame
    assert off[-1, 0] == pytest.approx(-0.2 * 54 / 60)
    fixed_root, fixed_feet = root.copy(), feet.copy()
    fixed_root[:, :2] += off
    fixed_feet[:, :, :2] += off[:, None]
    d = stance_drift(fixed_feet, fixed_root, 1 / 60, 0.25)
    assert d["foot_speed"] == pytest.approx(0.0, abs=1e-12) and d["implied_ratio"] == pytest.approx(1.0)
    assert d["root_speed"] == pytest.approx((119 - 54 * 0.2) / 119)  # 1 m/s, less 0.2 m/s in 54 of 119 steps
    assert np.array_equal(fixed_feet[:, :, 2], feet[:, :, 2])  # heights untouched
