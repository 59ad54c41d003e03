"""Every rotation function against scipy's Rotation (or a hand value), max error < 1e-5."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation, Slerp

from ampkit import rotations as R

RNG = np.random.default_rng(0)
N = 500


def wxyz(r: Rotation) -> np.ndarray:
    q = r.as_quat()  # scipy is x, y, z, w
    return q[..., [3, 0, 1, 2]]


def to_scipy(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(np.asarray(q)[..., [1, 2, 3, 0]])


def same_rotation(q1: np.ndarray, q2: np.ndarray) -> float:
    """Max error between rotations, up to the quaternion's sign."""
    d = np.minimum(np.abs(q1 - q2).max(-1), np.abs(q1 + q2).max(-1))
    return float(d.max())


@pytest.fixture
def rots() -> Rotation:
    return Rotation.random(N, random_state=1)


def test_quat_mul_matches_scipy(rots):
    other = Rotation.random(N, random_state=2)
    got = R.quat_mul(wxyz(rots), wxyz(other))
    assert same_rotation(got, wxyz(rots * other)) < 1e-5


def test_quat_mul_hand_value():
    # 90 deg about z, then 90 deg about x: a = q_x * q_z maps x -> (z-rot) y -> (x-rot) z.
    qz = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    qx = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])
    v = R.quat_rotate(R.quat_mul(qx, qz), np.array([1.0, 0, 0]))
    np.testing.assert_allclose(v, [0, 0, 1], atol=1e-12)


def test_conj_is_inverse(rots):
    q = wxyz(rots)
    ident = R.quat_mul(q, R.quat_conj(q))
    np.testing.assert_allclose(np.abs(ident[:, 0]), 1.0, atol=1e-12)
    assert same_rotation(R.quat_conj(q), wxyz(rots.inv())) < 1e-5


def test_rotate_and_inverse(rots):
    v = RNG.normal(size=(N, 3))
    got = R.quat_rotate(wxyz(rots), v)
    np.testing.assert_allclose(got, rots.apply(v), atol=1e-5)
    np.testing.assert_allclose(R.quat_rotate_inverse(wxyz(rots), got), v, atol=1e-5)


def test_rotate_broadcasts_one_quaternion_over_many_vectors():
    q = wxyz(Rotation.random(random_state=3))
    v = RNG.normal(size=(7, 3))
    np.testing.assert_allclose(R.quat_rotate(q, v), to_scipy(q).apply(v), atol=1e-6)


def test_matrix_round_trip(rots):
    m = R.quat_to_matrix(wxyz(rots))
    np.testing.assert_allclose(m, rots.as_matrix(), atol=1e-5)
    assert same_rotation(R.matrix_to_quat(rots.as_matrix()), wxyz(rots)) < 1e-5


def test_matrix_to_quat_all_branches():
    # 180 degree rotations about each axis exercise the non-trace branches.
    for axis in np.eye(3):
        r = Rotation.from_rotvec(np.pi * axis)
        assert same_rotation(R.matrix_to_quat(r.as_matrix()), wxyz(r)) < 1e-6


def test_axis_angle_and_exp_map(rots):
    rv = rots.as_rotvec()
    np.testing.assert_allclose(R.quat_to_exp_map(wxyz(rots)), rv, atol=1e-5)
    assert same_rotation(R.exp_map_to_quat(rv), wxyz(rots)) < 1e-5
    axis, angle = R.quat_to_axis_angle(wxyz(rots))
    np.testing.assert_allclose(axis * angle[:, None], rv, atol=1e-5)
    assert same_rotation(R.quat_from_axis_angle(axis, angle), wxyz(rots)) < 1e-5


def test_exp_map_zero_rotation_is_exact():
    q = R.exp_map_to_quat(np.zeros((2, 3)))
    np.testing.assert_array_equal(q, [[1, 0, 0, 0], [1, 0, 0, 0]])
    np.testing.assert_array_equal(R.quat_to_exp_map(np.array([1.0, 0, 0, 0])), [0, 0, 0])
    tiny = np.array([1e-7, -2e-7, 3e-7])
    np.testing.assert_allclose(R.quat_to_exp_map(R.exp_map_to_quat(tiny)), tiny, rtol=1e-6, atol=1e-15)
    # Gradients through the zero rotation are finite (training uses exp maps as actions).
    e = torch.zeros(3, 3, requires_grad=True)
    R.exp_map_to_quat(e).sum().backward()
    assert torch.isfinite(e.grad).all()


def test_slerp_matches_scipy(rots):
    other = Rotation.random(N, random_state=4)
    t = RNG.uniform(size=N)
    got = R.quat_slerp(wxyz(rots), wxyz(other), t)
    expected = np.stack([wxyz(Slerp([0, 1], Rotation.concatenate([rots[i], other[i]]))(t[i])) for i in range(N)])
    assert same_rotation(got, expected) < 1e-5


def test_slerp_endpoints_and_antipodal():
    q0 = wxyz(Rotation.from_rotvec([0.3, -0.2, 0.1]))
    q1 = wxyz(Rotation.from_rotvec([-1.0, 0.5, 2.0]))
    assert same_rotation(R.quat_slerp(q0, q1, np.array(0.0)), q0) < 1e-7
    assert same_rotation(R.quat_slerp(q0, q1, np.array(1.0)), q1) < 1e-7
    # -q0 is the same rotation as q0: slerp between them must stay at q0, never swing 360 deg.
    for t in (0.25, 0.5, 0.75):
        assert same_rotation(R.quat_slerp(q0, -q0, np.array(t)), q0) < 1e-7
    # Antipodal representation of a different rotation takes the short arc (same as +q1).
    np.testing.assert_allclose(
        np.abs(R.quat_slerp(q0, -q1, np.array(0.3))), np.abs(R.quat_slerp(q0, q1, np.array(0.3))), atol=1e-7
    )
    # Half-way between identity and 90 deg about z is 45 deg about z.
    half = R.quat_slerp(np.array([1.0, 0, 0, 0]), wxyz(Rotation.from_euler("z", 90, degrees=True)), np.array(0.5))
    assert same_rotation(half, wxyz(Rotation.from_euler("z", 45, degrees=True))) < 1e-7


def test_rpy_matches_urdf_convention():
    rpy = RNG.uniform(-np.pi, np.pi, size=(N, 3))
    expected = Rotation.from_euler("xyz", rpy)  # extrinsic x, y, z == Rz(yaw) Ry(pitch) Rx(roll)
    assert same_rotation(R.quat_from_rpy(rpy), wxyz(expected)) < 1e-5


def test_heading_extraction_and_removal():
    yaw = RNG.uniform(-np.pi, np.pi, size=N)
    tilt = Rotation.from_euler("xy", RNG.uniform(-0.6, 0.6, size=(N, 2)))  # tilts below 35 deg keep +x forward
    r = Rotation.from_euler("z", yaw[:, None]) * tilt
    q = wxyz(r)
    fwd = r.apply([1.0, 0, 0])
    np.testing.assert_allclose(R.heading_angle(q), np.arctan2(fwd[:, 1], fwd[:, 0]), atol=1e-6)
    pure = Rotation.from_euler("z", yaw[:, None])
    np.testing.assert_allclose(R.heading_angle(wxyz(pure)), yaw, atol=1e-6)
    assert same_rotation(R.heading_quat(wxyz(pure)), wxyz(pure)) < 1e-6
    local = R.remove_heading(q)
    np.testing.assert_allclose(R.heading_angle(local), 0.0, atol=1e-6)
    assert same_rotation(R.quat_mul(R.heading_quat(q), local), q) < 1e-6
    # The heading frame maps the forward vector onto the x-z plane.
    v = R.quat_rotate(R.heading_quat_inv(q), fwd)
    np.testing.assert_allclose(v[:, 1], 0.0, atol=1e-6)
    assert (v[:, 0] > 0).all()


def test_tan_norm_encoding(rots):
    q = wxyz(rots)
    tn = R.quat_to_tan_norm(q)
    m = rots.as_matrix()
    np.testing.assert_allclose(tn[:, :3], m[:, :, 0], atol=1e-5)
    np.testing.assert_allclose(tn[:, 3:], m[:, :, 2], atol=1e-5)
    assert same_rotation(R.tan_norm_to_quat(tn), q) < 1e-5


def test_angular_velocity_world_and_local(rots):
    omega = RNG.normal(size=(N, 3))
    dt = 0.01
    step = Rotation.from_rotvec(omega * dt)
    q0 = wxyz(rots)
    q1_world = wxyz(step * rots)  # rotating about a world-fixed axis
    np.testing.assert_allclose(R.quat_angular_velocity(q0, q1_world, dt), omega, atol=1e-5)
    q1_local = wxyz(rots * step)  # about a body-fixed axis
    np.testing.assert_allclose(R.quat_angular_velocity(q0, q1_local, dt, local=True), omega, atol=1e-5)


def test_torch_in_torch_out_and_dtype():
    q = torch.tensor(wxyz(Rotation.random(4, random_state=5)), dtype=torch.float32)
    v = torch.randn(4, 3)
    out = R.quat_rotate(q, v)
    assert isinstance(out, torch.Tensor) and out.dtype == torch.float32
    np.testing.assert_allclose(out.numpy(), to_scipy(q.double().numpy()).apply(v.double().numpy()), atol=1e-5)
    assert isinstance(R.quat_rotate(q.numpy(), v.numpy()), np.ndarray)
