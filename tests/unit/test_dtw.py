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


# `ampkit eval` compares a policy episode with its reference clip played over the same times:
# both have T = round(seconds * control_hz) + 1 frames, 301 for the default 10 s at 30 Hz.
EVAL_FRAMES = round(10.0 * 30.0) + 1


def dtw_path_reference(cost):
    """Brute force: the double-loop recursion, then a walk back from the end along a cheapest predecessor."""
    n, m = cost.shape
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            acc[i, j] = cost[i - 1, j - 1] + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    path, i, j = [(n - 1, m - 1)], n, m
    while (i, j) != (1, 1):
        i, j = min(((i - 1, j - 1), (i - 1, j), (i, j - 1)), key=lambda ij: acc[ij])
        path.append((i - 1, j - 1))
    return acc[n, m], path[::-1]


def pose_error_reference(pred, ref):
    """The pose error from its definition: root-relative joints, mean joint distance per frame pair, path mean."""
    p, r = pred[:, 1:] - pred[:, :1], ref[:, 1:] - ref[:, :1]
    cost = np.sqrt(((p[:, None] - r[None]) ** 2).sum(-1)).mean(-1)
    _, path = dtw_path_reference(cost)
    return float(np.mean([cost[i, j] for i, j in path]))


def straight_line_motion(frames, speeds, seed=0):
    """``[frames, 1 + J, 3]``: a root on a drifting path and J joints that leave it at ``speeds`` (m/frame)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(len(speeds), 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    t = np.arange(frames, dtype=np.float64)[:, None, None]
    offsets = rng.normal(size=(len(speeds), 3)) * 0.3
    root = np.stack([0.03 * t[:, 0, 0], 0.01 * np.sin(t[:, 0, 0] / 7), np.full(frames, 0.9)], axis=-1)
    joints = root[:, None] + offsets[None] + t * np.asarray(speeds)[None, :, None] * u[None]
    return np.concatenate((root[:, None], joints), axis=1)


def test_pose_error_of_a_late_start_at_the_evaluation_length_by_hand():
    # Policy and reference both EVAL_FRAMES long (as in `ampkit eval`); the policy holds the first
    # pose for k frames, then moves like the reference: pred[t] = ref[max(t - k, 0)]. Each joint moves
    # along a straight line at constant speed s_j from the root, so frames differ by |dt| * mean(s).
    # Reference frames T-k .. T-1 lie beyond every policy frame: each costs at least (j - (T-1-k)) * mean(s)
    # and is met once by the last policy frame; every other pair on the path costs 0. Total
    # mean(s) * k (k + 1) / 2 over a path of (k + 1) + (T - 1 - k) + k = T + k pairs.
    T, k = EVAL_FRAMES, 5
    speeds = 0.002 * np.arange(1, 15)  # 14 joints, 2 to 28 mm per frame: mean 15 mm per frame
    ref = straight_line_motion(T, speeds)
    pred = ref[np.maximum(np.arange(T) - k, 0)] + np.array([4.0, -1.0, 0.0])  # elsewhere on the floor: no matter
    want = 0.015 * k * (k + 1) / 2 / (T + k)  # 0.225 / 306 = 0.000735... m
    assert pose_error_dtw(pred, ref) == pytest.approx(want, rel=1e-9)
    assert pose_error_reference(pred, ref) == pytest.approx(want, rel=1e-9)
    # The path is the one worked out above.
    p, r = pred[:, 1:] - pred[:, :1], ref[:, 1:] - ref[:, :1]
    total, path = dtw(np.linalg.norm(p[:, None] - r[None], axis=-1).mean(-1))
    assert total == pytest.approx(0.015 * k * (k + 1) / 2, rel=1e-9) and len(path) == T + k
    assert path[: k + 2] == [(i, 0) for i in range(k + 1)] + [(k + 1, 1)]
    assert path[-k - 1 :] == [(T - 1, j) for j in range(T - 1 - k, T)]


def test_pose_error_of_a_slower_policy_at_the_evaluation_length_matches_brute_force():
    # A policy at 0.9x the reference's tempo (linear interpolation), both EVAL_FRAMES long, on a wiggly
    # motion: the DTW error equals the brute-force double loop's and lies below the frame-by-frame error.
    rng = np.random.default_rng(1)
    T = EVAL_FRAMES
    t = np.arange(T, dtype=np.float64)
    phase = rng.uniform(0, 2 * np.pi, size=(15, 3))
    amp = rng.uniform(0.05, 0.4, size=(15, 3))

    def motion(time):
        x = amp * np.sin(2 * np.pi * time[:, None, None] / 38.0 + phase)  # a 38-frame (1.27 s) gait cycle
        x[:, 0] += np.stack((0.03 * time, 0.0 * time, 0.9 + 0.0 * time), axis=-1)  # the root travels along x
        return x

    ref, slow = motion(t), motion(0.9 * t)
    got = pose_error_dtw(slow, ref)
    assert got == pytest.approx(pose_error_reference(slow, ref), rel=1e-12)
    frame_by_frame = np.linalg.norm((slow[:, 1:] - slow[:, :1]) - (ref[:, 1:] - ref[:, :1]), axis=-1).mean()
    assert got < 0.5 * frame_by_frame
    # Translation of the whole motion does not count: root-relative.
    assert pose_error_dtw(slow + np.array([3.0, -2.0, 0.5]), ref) == pytest.approx(got, rel=1e-12)
    assert pose_error_dtw(ref, ref) == 0.0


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
