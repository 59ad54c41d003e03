"""DTW and the DTW pose error against a plain double loop and hand-computed values."""

import numpy as np
import pytest

from ampkit.eval.dtw import dtw, pose_error_dtw


def dtw_reference(cost):
    n, m = cost.shape
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            acc[i, j] = cost[i - 1, j - 1] + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    return acc[n, m]


def test_dtw_matches_double_loop_on_random_costs():
    rng = np.random.default_rng(0)
    for n, m in ((1, 1), (1, 5), (7, 3), (20, 31)):
        cost = rng.uniform(size=(n, m))
        total, path = dtw(cost)
        assert total == pytest.approx(dtw_reference(cost), rel=1e-12)
        assert path[0] == (0, 0) and path[-1] == (n - 1, m - 1)
        steps = np.diff(np.array(path), axis=0)
        assert set(map(tuple, steps)) <= {(1, 0), (0, 1), (1, 1)}
        assert sum(cost[i, j] for i, j in path) == pytest.approx(total, rel=1e-12)


def test_dtw_hand_example():
    # x = [0, 1, 2], y = [0, 2]: best path (0,0) (1,0)|(1,1) (2,1) with |.| costs 0 + 1 + 0 = 1.
    x, y = np.array([0.0, 1.0, 2.0]), np.array([0.0, 2.0])
    total, path = dtw(np.abs(x[:, None] - y[None]))
    assert total == 1.0 and len(path) == 3


def test_pose_error_is_zero_for_a_time_warped_copy_and_invariant_to_root_translation():
    rng = np.random.default_rng(1)
    ref = np.cumsum(rng.normal(size=(40, 15, 3)) * 0.01, axis=0)
    slow = np.repeat(ref, 2, axis=0)[:70]  # the same motion at half speed (first 35 frames)
    assert pose_error_dtw(slow, ref[:35]) == pytest.approx(0.0, abs=1e-12)
    moved = ref + np.array([3.0, -2.0, 0.5])  # root-relative: translation does not count
    assert pose_error_dtw(moved, ref) == pytest.approx(0.0, abs=1e-12)
    # Frame-by-frame it would not be zero: the half-speed copy is out of phase.
    assert np.linalg.norm((slow[:35] - slow[:35, :1]) - (ref[:35] - ref[:35, :1]), axis=-1).mean() > 1e-3


def test_pose_error_known_offset():
    # Every non-root joint displaced by 3 cm while the root stays: 3 cm.
    ref = np.zeros((10, 4, 3))
    ref[:, 1:, 2] = np.arange(1, 4)
    pred = ref.copy()
    pred[:, 1:, 0] += 0.03
    assert pose_error_dtw(pred, ref) == pytest.approx(0.03, abs=1e-12)


def test_pose_error_rejects_mismatched_joints():
    with pytest.raises(ValueError, match="same J"):
        pose_error_dtw(np.zeros((5, 3, 3)), np.zeros((5, 4, 3)))
