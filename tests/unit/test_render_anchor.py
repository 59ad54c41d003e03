"""Re-anchoring the reference beside the policy (ampkit.eval.anchor) against hand-worked poses."""

import numpy as np
import pytest
import torch

from ampkit.errors import ConfigError
from ampkit.eval.anchor import anchor_frames, facing_yaw, reanchor_qpos
from ampkit.motion.clip import load_clip
from ampkit.motion.library import MotionLibrary

C, S = np.cos(np.pi / 4), np.sin(np.pi / 4)
YAW90 = np.array([C, 0.0, 0.0, S])  # rotation of +90 degrees about z
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _qpos(pos: np.ndarray, rot: np.ndarray, joint: float = 0.3) -> np.ndarray:
    """``[T, 8]`` rows: root position, root quaternion and one joint coordinate."""
    n = len(pos)
    return np.concatenate([pos, np.broadcast_to(rot, (n, 4)), np.full((n, 1), joint)], axis=1)


# The reference walks +x at 1 m/s facing +x; the policy walks +y at 0.5 m/s facing +y, from (2, 3).
# Frames are 1 s apart. The offset puts the reference 1 m to the policy's left, which is world -x.
T4 = np.arange(4.0)
REF = _qpos(np.stack([T4, 0 * T4, 0.9 + 0 * T4], 1), IDENTITY)
POL = _qpos(np.stack([2 + 0 * T4, 3 + 0.5 * T4, 0.8 + 0 * T4], 1), YAW90, joint=-1.0)
LEFT = np.array([-1.0, 0.0, 0.0])


def test_loop_anchors_put_the_reference_beside_the_policy_at_its_heading() -> None:
    out = reanchor_qpos(REF, POL, np.array([True, False, True, False]), LEFT)
    # Anchor 0: at (2, 3) + (-1, 0), then 1 m per frame along the policy's +y; anchor 2 pulls it back
    # to the policy (2, 4) + (-1, 0). The height stays the reference's 0.9.
    np.testing.assert_allclose(out[:, 0:3], [[1, 3, 0.9], [1, 4, 0.9], [1, 4, 0.9], [1, 5, 0.9]], atol=1e-9)
    np.testing.assert_allclose(out[:, 3:7], np.tile(YAW90, (4, 1)), atol=1e-9)
    np.testing.assert_allclose(facing_yaw(out[:, 3:7]), np.pi / 2, atol=1e-9)
    np.testing.assert_array_equal(out[:, 7], 0.3)  # limbs are the reference's
    np.testing.assert_array_equal(REF[:, 0], T4)  # the input is not modified


def test_continuous_and_none() -> None:
    cont = reanchor_qpos(REF, POL, np.ones(4, dtype=bool), LEFT)
    np.testing.assert_allclose(cont[:, 0:3], np.stack([1 + 0 * T4, 3 + 0.5 * T4, 0.9 + 0 * T4], 1), atol=1e-9)
    np.testing.assert_allclose(cont[:, 3:7], np.tile(YAW90, (4, 1)), atol=1e-9)
    none = reanchor_qpos(REF, POL, np.zeros(4, dtype=bool), LEFT)
    np.testing.assert_allclose(none[:, 0:3], np.stack([T4 - 1, 0 * T4, 0.9 + 0 * T4], 1), atol=1e-9)
    np.testing.assert_array_equal(none[:, 3:7], REF[:, 3:7])


def test_tilt_is_kept_and_only_heading_replaced() -> None:
    # The reference faces 30 degrees, pitched 20 degrees about its y axis, walking 1 m/s along its heading.
    c15, s15, c10, s10 = np.cos(np.pi / 12), np.sin(np.pi / 12), np.cos(np.pi / 18), np.sin(np.pi / 18)
    z30_y20 = np.array([c15 * c10, -s15 * s10, c15 * s10, s15 * c10])  # Rz(30) * Ry(20), multiplied out by hand
    step = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6), 0.0])
    ref = _qpos(T4[:, None] * step + [0, 0, 0.9], z30_y20)
    out = reanchor_qpos(ref, POL, np.array([True, False, False, False]), LEFT)
    # Turned by 60 degrees about z at frame 0: it now walks +y from (1, 3), facing 90 degrees.
    np.testing.assert_allclose(out[:, 0:3], np.stack([1 + 0 * T4, 3 + T4, 0.9 + 0 * T4], 1), atol=1e-9)
    z90_y20 = np.array([C * c10, -S * s10, C * s10, S * c10])  # Rz(90) * Ry(20), by the same product
    np.testing.assert_allclose(out[:, 3:7], np.tile(z90_y20, (4, 1)), atol=1e-9)
    np.testing.assert_allclose(facing_yaw(out[:, 3:7]), np.pi / 2, atol=1e-9)


def test_heading_offset_defines_the_facing() -> None:
    # A character whose root frame is turned -90 degrees from its facing (root_rot * Rz(90) faces forward):
    # the policy's root is the identity, so it faces +y; the reference's root is Rz(-90), facing +x.
    minus90 = np.array([C, 0.0, 0.0, -S])
    ref = _qpos(np.stack([T4, 0 * T4, 0.9 + 0 * T4], 1), minus90)
    pol = _qpos(POL[:, 0:3], IDENTITY)
    out = reanchor_qpos(ref, pol, np.array([True, False, False, False]), LEFT, heading_offset=YAW90)
    np.testing.assert_allclose(out[:, 0:3], np.stack([1 + 0 * T4, 3 + T4, 0.9 + 0 * T4], 1), atol=1e-9)
    np.testing.assert_allclose(out[:, 3:7], np.tile(IDENTITY, (4, 1)), atol=1e-9)  # the policy's root rotation
    np.testing.assert_allclose(facing_yaw(out[:, 3:7], YAW90), np.pi / 2, atol=1e-9)
    np.testing.assert_allclose(facing_yaw(ref[:, 3:7], YAW90), 0.0, atol=1e-9)


def test_anchor_frames() -> None:
    # A 0.25 s cycle sampled at 10 fps starts its cycles 1 and 2 at 0.25 s (first frame 0.3 s) and 0.5 s.
    assert np.flatnonzero(anchor_frames("loop", 8, 10.0, 0.25)).tolist() == [0, 3, 5]
    assert np.flatnonzero(anchor_frames("loop", 8, 10.0, 0.2)).tolist() == [0, 2, 4, 6]
    assert np.flatnonzero(anchor_frames("loop", 8, 10.0, None)).tolist() == [0]
    assert anchor_frames("continuous", 5, 10.0).all() and not anchor_frames("none", 5, 10.0).any()
    with pytest.raises(ConfigError, match="anchor"):
        anchor_frames("sometimes", 5, 10.0)


def test_loop_anchors_are_where_the_library_wraps() -> None:
    """Over 10 s at 30 fps, the loop anchors are the frames at which MotionLibrary counts a new cycle."""
    clip = load_clip("humanoid3d_walk")
    lib = MotionLibrary([clip], dtype=torch.float64)
    n = 301
    _, _, cycle = lib.frame_blend(torch.zeros(n, dtype=torch.long), torch.arange(n, dtype=torch.float64) / 30.0)
    wraps = np.flatnonzero(np.diff(cycle.numpy()) > 0) + 1
    assert len(wraps) == 7  # 10 s of a 1.27 s cycle
    anchors = np.flatnonzero(anchor_frames("loop", n, 30.0, clip.duration))
    assert anchors.tolist() == [0, *wraps.tolist()]
