"""Batched rotation maths with quaternions in (w, x, y, z) order.

Every function takes ``torch.Tensor`` or ``numpy.ndarray`` inputs with any leading batch
shape ``[...]`` and returns the same kind it was given (numpy in, numpy out). Numpy inputs
are computed in float64 through torch, so there is one implementation of each formula.

Conventions: a quaternion ``q`` rotates a vector ``v`` as ``q v q*``; ``quat_mul(a, b)``
applies ``b`` first, then ``a``. The exponential map of a rotation is its axis times its
angle in radians. The heading is the yaw about world +z of the rotated forward axis (+x).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeAlias, TypeVar

import numpy as np
import torch

#: A ``torch.Tensor`` or a ``numpy.ndarray``; the bodies below are written against torch.
Array: TypeAlias = Any
_EPS = 1e-9

F = TypeVar("F", bound=Callable[..., Any])


def _to_torch(a: Any) -> Any:
    """Convert numpy arrays and plain numbers (not bools) to float64 tensors."""
    if isinstance(a, np.ndarray) or (isinstance(a, float | int) and not isinstance(a, bool)):
        return torch.from_numpy(np.array(a, dtype=np.float64))
    return a


def _numpy_compatible(fn: F) -> F:
    """Let a torch implementation accept numpy arrays (and return numpy arrays)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        is_np = any(isinstance(a, np.ndarray) for a in (*args, *kwargs.values()))
        if not is_np:
            return fn(*args, **kwargs)
        conv = [_to_torch(a) for a in args]
        kconv = {k: _to_torch(v) for k, v in kwargs.items()}
        out = fn(*conv, **kconv)
        if isinstance(out, tuple):
            return tuple(o.numpy() for o in out)
        return out.numpy()

    return wrapper  # type: ignore[return-value]


@_numpy_compatible
def quat_mul(a: Array, b: Array) -> Array:
    """Hamilton product ``a * b`` (apply ``b``, then ``a``).

    Args:
        a: ``[..., 4]`` quaternions (w, x, y, z).
        b: ``[..., 4]`` quaternions, broadcastable with ``a``.

    Returns:
        ``[..., 4]`` product.
    """
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        dim=-1,
    )


@_numpy_compatible
def quat_conj(q: Array) -> Array:
    """Conjugate (the inverse of a unit quaternion). ``[..., 4] -> [..., 4]``."""
    return q * q.new_tensor([1.0, -1.0, -1.0, -1.0])


@_numpy_compatible
def quat_normalize(q: Array) -> Array:
    """Scale to unit norm. ``[..., 4] -> [..., 4]``."""
    return q / q.norm(dim=-1, keepdim=True).clamp_min(_EPS)


@_numpy_compatible
def quat_canonical(q: Array) -> Array:
    """Pick the sign with ``w >= 0`` (the same rotation). ``[..., 4] -> [..., 4]``."""
    return torch.where(q[..., :1] < 0, -q, q)


@_numpy_compatible
def quat_rotate(q: Array, v: Array) -> Array:
    """Rotate vectors by unit quaternions.

    Args:
        q: ``[..., 4]`` unit quaternions.
        v: ``[..., 3]`` vectors, broadcastable with ``q``.

    Returns:
        ``[..., 3]`` rotated vectors ``q v q*``.
    """
    w = q[..., :1]
    u, v = torch.broadcast_tensors(q[..., 1:], v)
    w = w.expand(*v.shape[:-1], 1)
    t = 2.0 * torch.linalg.cross(u, v)
    return v + w * t + torch.linalg.cross(u, t)


@_numpy_compatible
def quat_rotate_inverse(q: Array, v: Array) -> Array:
    """Rotate vectors by the inverse of unit quaternions. ``[..., 4], [..., 3] -> [..., 3]``."""
    return quat_rotate(quat_conj(q), v)


@_numpy_compatible
def quat_to_matrix(q: Array) -> Array:
    """Rotation matrices of unit quaternions. ``[..., 4] -> [..., 3, 3]``."""
    w, x, y, z = quat_normalize(q).unbind(-1)
    rows = (
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    )  # fmt: skip
    return torch.stack(rows, dim=-1).reshape(*q.shape[:-1], 3, 3)


@_numpy_compatible
def matrix_to_quat(m: Array) -> Array:
    """Unit quaternions (w >= 0) of rotation matrices. ``[..., 3, 3] -> [..., 4]``.

    Uses the numerically best of the four Shepperd branches for each matrix.
    """
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    cands = torch.stack(
        (
            torch.stack(
                (1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]), -1
            ),
            torch.stack(
                (
                    m[..., 2, 1] - m[..., 1, 2],
                    1 + m00 - m11 - m22,
                    m[..., 0, 1] + m[..., 1, 0],
                    m[..., 0, 2] + m[..., 2, 0],
                ),
                -1,
            ),
            torch.stack(
                (
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 0, 1] + m[..., 1, 0],
                    1 - m00 + m11 - m22,
                    m[..., 1, 2] + m[..., 2, 1],
                ),
                -1,
            ),
            torch.stack(
                (
                    m[..., 1, 0] - m[..., 0, 1],
                    m[..., 0, 2] + m[..., 2, 0],
                    m[..., 1, 2] + m[..., 2, 1],
                    1 - m00 - m11 + m22,
                ),
                -1,
            ),
        ),
        dim=-2,
    )  # [..., 4 branches, 4]
    diag = torch.stack((trace, m00, m11, m22), dim=-1)
    best = diag.argmax(dim=-1, keepdim=True)
    q = torch.gather(cands, -2, best[..., None].expand(*best.shape, 4)).squeeze(-2)
    return quat_canonical(quat_normalize(q))


@_numpy_compatible
def quat_from_axis_angle(axis: Array, angle: Array) -> Array:
    """Quaternions rotating by ``angle`` about ``axis``.

    Args:
        axis: ``[..., 3]`` axes (normalised here).
        angle: ``[...]`` angles in radians.

    Returns:
        ``[..., 4]`` unit quaternions.
    """
    axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(_EPS)
    half = 0.5 * angle[..., None]
    return torch.cat((torch.cos(half), axis * torch.sin(half)), dim=-1)


@_numpy_compatible
def quat_to_axis_angle(q: Array) -> tuple[Array, Array]:
    """Axis and angle in ``[0, pi]`` of unit quaternions.

    Returns:
        ``([..., 3] axis, [...] angle)``; the axis is +x for a zero rotation.
    """
    q = quat_canonical(quat_normalize(q))
    s = q[..., 1:].norm(dim=-1)
    angle = 2.0 * torch.atan2(s, q[..., 0])
    default = torch.zeros_like(q[..., 1:])
    default[..., 0] = 1.0
    axis = torch.where(s[..., None] > _EPS, q[..., 1:] / s.clamp_min(_EPS)[..., None], default)
    return axis, angle


@_numpy_compatible
def exp_map_to_quat(e: Array) -> Array:
    """Quaternions of exponential maps (axis * angle). ``[..., 3] -> [..., 4]``.

    Exact at zero rotation: uses ``sin(a/2)/a`` with its Taylor series near ``a = 0``.
    """
    angle = e.norm(dim=-1, keepdim=True)
    small = angle < 1e-4
    safe = torch.where(small, torch.ones_like(angle), angle)
    k = torch.where(small, 0.5 - angle * angle / 48.0, torch.sin(0.5 * safe) / safe)
    return torch.cat((torch.cos(0.5 * angle), e * k), dim=-1)


@_numpy_compatible
def quat_to_exp_map(q: Array) -> Array:
    """Exponential maps (angle in ``[0, pi]``) of unit quaternions. ``[..., 4] -> [..., 3]``."""
    q = quat_canonical(quat_normalize(q))
    s = q[..., 1:].norm(dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(s, q[..., :1])
    small = s < 1e-6
    k = torch.where(small, 2.0 / q[..., :1].clamp_min(_EPS), angle / s.clamp_min(_EPS))
    return q[..., 1:] * k


@_numpy_compatible
def quat_slerp(q0: Array, q1: Array, t: Array) -> Array:
    """Spherical linear interpolation along the shorter arc.

    Args:
        q0: ``[..., 4]`` unit quaternions at ``t = 0``.
        q1: ``[..., 4]`` unit quaternions at ``t = 1``.
        t: ``[...]`` blend factors (expected in ``[0, 1]``).

    Returns:
        ``[..., 4]`` unit quaternions. Antipodal inputs (``q1 = -q0``) give ``q0``, the same
        rotation; nearly equal inputs fall back to normalised linear interpolation.
    """
    t = t[..., None]
    dot = (q0 * q1).sum(-1, keepdim=True)
    q1 = torch.where(dot < 0, -q1, q1)
    dot = dot.abs().clamp(max=1.0)
    theta = torch.acos(dot)
    sin_theta = torch.sin(theta)
    near = sin_theta < 1e-6
    safe = torch.where(near, torch.ones_like(sin_theta), sin_theta)
    w0 = torch.where(near, 1.0 - t, torch.sin((1.0 - t) * theta) / safe)
    w1 = torch.where(near, t, torch.sin(t * theta) / safe)
    return quat_normalize(w0 * q0 + w1 * q1)


@_numpy_compatible
def quat_from_rpy(rpy: Array) -> Array:
    """Quaternions of URDF roll-pitch-yaw angles (``R = Rz(yaw) Ry(pitch) Rx(roll)``).

    ``[..., 3] -> [..., 4]``.
    """
    ex = rpy.new_tensor([1.0, 0.0, 0.0])
    ey = rpy.new_tensor([0.0, 1.0, 0.0])
    ez = rpy.new_tensor([0.0, 0.0, 1.0])
    qx = quat_from_axis_angle(ex.expand_as(rpy), rpy[..., 0])
    qy = quat_from_axis_angle(ey.expand_as(rpy), rpy[..., 1])
    qz = quat_from_axis_angle(ez.expand_as(rpy), rpy[..., 2])
    return quat_mul(qz, quat_mul(qy, qx))


@_numpy_compatible
def heading_angle(q: Array) -> Array:
    """Yaw about world +z of the rotated +x axis. ``[..., 4] -> [...]`` radians in ``(-pi, pi]``."""
    fwd = quat_rotate(q, q.new_tensor([1.0, 0.0, 0.0]).expand(*q.shape[:-1], 3))
    return torch.atan2(fwd[..., 1], fwd[..., 0])


@_numpy_compatible
def heading_quat(q: Array) -> Array:
    """The rotation about world +z by the heading of ``q``. ``[..., 4] -> [..., 4]``."""
    yaw = heading_angle(q)
    z = torch.zeros_like(yaw)
    half = 0.5 * yaw
    return torch.stack((torch.cos(half), z, z, torch.sin(half)), dim=-1)


@_numpy_compatible
def heading_quat_inv(q: Array) -> Array:
    """The inverse heading rotation: maps world vectors into the heading frame. ``[..., 4] -> [..., 4]``."""
    return quat_conj(heading_quat(q))


@_numpy_compatible
def remove_heading(q: Array) -> Array:
    """Express rotations in their own heading frame (yaw removed). ``[..., 4] -> [..., 4]``."""
    return quat_mul(heading_quat_inv(q), q)


@_numpy_compatible
def quat_to_tan_norm(q: Array) -> Array:
    """6D tangent-normal encoding: the rotated +x (tangent) and +z (normal) axes.

    ``[..., 4] -> [..., 6]``; continuous in the rotation, unlike quaternions or Euler angles.
    """
    shape = (*q.shape[:-1], 3)
    tan = quat_rotate(q, q.new_tensor([1.0, 0.0, 0.0]).expand(shape))
    norm = quat_rotate(q, q.new_tensor([0.0, 0.0, 1.0]).expand(shape))
    return torch.cat((tan, norm), dim=-1)


@_numpy_compatible
def tan_norm_to_quat(tn: Array) -> Array:
    """Inverse of :func:`quat_to_tan_norm` (Gram-Schmidt on the two axes). ``[..., 6] -> [..., 4]``."""
    x = tn[..., :3] / tn[..., :3].norm(dim=-1, keepdim=True).clamp_min(_EPS)
    z = tn[..., 3:] - (tn[..., 3:] * x).sum(-1, keepdim=True) * x
    z = z / z.norm(dim=-1, keepdim=True).clamp_min(_EPS)
    y = torch.linalg.cross(z, x)
    return matrix_to_quat(torch.stack((x, y, z), dim=-1))


@_numpy_compatible
def quat_angular_velocity(q0: Array, q1: Array, dt: Array | float, local: bool = False) -> Array:
    """Constant angular velocity that turns ``q0`` into ``q1`` in ``dt`` seconds.

    Args:
        q0: ``[..., 4]`` start rotations.
        q1: ``[..., 4]`` end rotations.
        dt: ``[...]`` or scalar time step in seconds (> 0).
        local: if True, return it in the rotating (child) frame, as MuJoCo's ball-joint
            ``qvel``; otherwise in the world (parent) frame.

    Returns:
        ``[..., 3]`` angular velocity in rad/s.
    """
    dq = quat_mul(quat_conj(q0), q1) if local else quat_mul(q1, quat_conj(q0))
    dt_t = torch.as_tensor(dt, dtype=q0.dtype)
    return quat_to_exp_map(dq) / (dt_t[..., None] if dt_t.ndim else dt_t)


#: Axis index of each Euler-angle letter.
_EULER_AXIS = {"X": 0, "Y": 1, "Z": 2}


def euler_to_quat(angles: np.ndarray, order: str) -> np.ndarray:
    """Quaternions of intrinsic Euler angles, composed in ``order``.

    Args:
        angles: ``[..., n]`` angles in radians, one per axis of ``order``.
        order: ``n`` axis letters (``"ZXY"``; any subset and order, ``""`` for none).

    Returns:
        ``[..., 4]`` (w, x, y, z) of ``R_order[0](a_0) R_order[1](a_1) ...``.
    """
    angles = np.asarray(angles, dtype=np.float64)
    q = np.zeros((*angles.shape[:-1], 4))
    q[..., 0] = 1.0
    for k, axis in enumerate(order):
        half = 0.5 * angles[..., k]
        step = np.zeros_like(q)
        step[..., 0] = np.cos(half)
        step[..., 1 + _EULER_AXIS[axis]] = np.sin(half)
        q = quat_mul(q, step)
    return q


def quat_to_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles of quaternions, the inverse of :func:`euler_to_quat` for 3 distinct axes.

    The middle angle lies in ``[-pi/2, pi/2]``, the others in ``(-pi, pi]``. At gimbal lock
    (middle angle at +-90 degrees) the last angle is set to 0.

    Args:
        q: ``[..., 4]`` unit quaternions.
        order: a permutation of ``"XYZ"``.

    Returns:
        ``[..., 3]`` angles in radians.
    """
    if sorted(order) != ["X", "Y", "Z"]:
        raise ValueError(f"order must be a permutation of XYZ, got {order!r}")
    i, j, k = (_EULER_AXIS[a] for a in order)
    e = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for the cyclic orders XYZ, YZX, ZXY
    m = quat_to_matrix(quat_normalize(np.asarray(q, dtype=np.float64)))
    cos_b = np.hypot(m[..., i, i], m[..., i, j])
    b = np.arctan2(e * m[..., i, k], cos_b)
    locked = cos_b < 1e-9
    a = np.where(locked, np.arctan2(e * m[..., k, j], m[..., j, j]), np.arctan2(-e * m[..., j, k], m[..., k, k]))
    c = np.where(locked, 0.0, np.arctan2(-e * m[..., i, j], m[..., i, i]))
    return np.stack((a, b, c), axis=-1)
