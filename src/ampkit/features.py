"""AMP discriminator features of a batched body state, and the K-frame history windows built from them.

One function, :func:`amp_features`, serves the simulator and the motion library alike, so the
discriminator compares like with like. Windows are ordered newest frame first,
``[f_t, f_{t-1}, ..., f_{t-K+1}]``, flattened to ``[B, K * F]``.
"""

from __future__ import annotations

import functools

import torch

from ampkit import rotations as R
from ampkit.characters.spec import CharacterSpec
from ampkit.motion.library import MotionLibrary
from ampkit.state import BodyState


@functools.lru_cache(maxsize=16)
def _layout(spec: CharacterSpec) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
    """``(ball dof start indices, hinge dof indices, key body indices)`` of a character."""
    skel = spec.skeleton()
    balls, hinges = [], []
    for kind, off in zip(skel.joint_kinds, skel.dof_offsets, strict=False):
        if kind == "ball":
            balls.append(off)
        elif kind == "hinge":
            hinges.append(off)
    keys = tuple(skel.body_index(n) for n in spec.key_bodies)
    return tuple(balls), tuple(hinges), keys


def amp_feature_dim(spec: CharacterSpec) -> int:
    """Length ``F`` of one frame of :func:`amp_features`: ``1 + 6 + 3 + 3 + 6 n_ball + n_hinge + ndof + 3 n_key``."""
    balls, hinges, keys = _layout(spec)
    return 13 + 6 * len(balls) + len(hinges) + spec.skeleton().num_dof + 3 * len(keys)


def amp_feature_groups(spec: CharacterSpec, num_frames: int = 1) -> dict[str, torch.Tensor]:
    """Indices of each feature group in a window of ``num_frames`` frames of :func:`amp_features`.

    Groups: ``root`` (height, 6D rotation, linear and angular velocity: 13 per frame),
    ``joint_rot`` (6 per ball joint, 1 per hinge), ``joint_vel`` (ndof) and ``end_effectors``
    (3 per key body). A window is ``[f_t, f_{t-1}, ...]`` flattened, so each group's indices
    repeat with stride ``F = amp_feature_dim(spec)``.

    Returns:
        ``{group: [num_frames * n_group] long indices}``, together a partition of ``range(K * F)``.
    """
    balls, hinges, keys = _layout(spec)
    sizes = {"root": 13, "joint_rot": 6 * len(balls) + len(hinges), "joint_vel": spec.skeleton().num_dof,
             "end_effectors": 3 * len(keys)}  # fmt: skip
    f = amp_feature_dim(spec)
    out, start = {}, 0
    for name, n in sizes.items():
        one = torch.arange(start, start + n)
        out[name] = (one[None, :] + f * torch.arange(num_frames)[:, None]).reshape(-1)
        start += n
    return out


def amp_features(state: BodyState, spec: CharacterSpec, global_obs: bool = False) -> torch.Tensor:
    """One frame of AMP features per character.

    In order: root height (1); root rotation as 6D tangent-normal (6), heading removed; root
    linear (3) and angular (3) velocity in the heading frame; joint rotations, 6D per ball
    joint then the angle of each hinge; joint velocities (ndof); key-body positions relative to
    the root in the heading frame (3 per key body). The root frame is first turned into the
    canonical x-forward, z-up frame by ``spec.heading_offset``. With ``global_obs`` the heading
    is not removed (root rotation, velocities and key-body offsets stay in world axes).

    Args:
        state: a :class:`BodyState` of batch ``B``.
        spec: the character (joint kinds, DoF layout, key bodies, heading offset).
        global_obs: keep world axes instead of the heading frame.

    Returns:
        ``[B, F]`` features, ``F = amp_feature_dim(spec)``.
    """
    balls, hinges, keys = _layout(spec)
    b = state.batch_size
    off = state.root_rot.new_tensor(spec.heading_offset).expand(b, 4)
    q = R.quat_mul(state.root_rot, off)
    if global_obs:
        rot, to_local = q, None
    else:
        to_local = R.heading_quat_inv(q)
        rot = R.quat_mul(to_local, q)

    def local(v: torch.Tensor) -> torch.Tensor:
        if to_local is None:
            return v
        return R.quat_rotate(to_local.reshape(b, *([1] * (v.dim() - 2)), 4).expand(*v.shape[:-1], 4), v)

    parts = [state.root_pos[:, 2:3], R.quat_to_tan_norm(rot), local(state.root_lin_vel), local(state.root_ang_vel)]
    if balls:
        idx = torch.tensor(balls, device=state.dof_pos.device)[:, None] + torch.arange(3, device=state.dof_pos.device)
        jq = R.exp_map_to_quat(state.dof_pos[:, idx])  # [B, n_ball, 4]
        parts.append(R.quat_to_tan_norm(jq).reshape(b, -1))
    if hinges:
        parts.append(state.dof_pos[:, list(hinges)])
    parts.append(state.dof_vel)
    if keys:
        rel = state.body_pos[:, list(keys)] - state.root_pos[:, None, :]
        parts.append(local(rel).reshape(b, -1))
    return torch.cat(parts, dim=-1)


def library_windows(
    library: MotionLibrary,
    spec: CharacterSpec,
    clip_ids: torch.Tensor,
    times: torch.Tensor,
    num_frames: int,
    dt: float,
    global_obs: bool = False,
) -> torch.Tensor:
    """Reference feature windows: frames at ``times, times - dt, ..., times - (K-1) dt`` (newest first).

    Args:
        library: the motion library.
        spec: the character.
        clip_ids: ``[n]`` clip indices.
        times: ``[n]`` window end times in seconds (earlier frames clamp at the clip start, or wrap to
            its end where the clip loops).
        num_frames: ``K``.
        dt: seconds between frames (the control step).
        global_obs: see :func:`amp_features`.

    Returns:
        ``[n, K, F]`` frames.
    """
    n = clip_ids.shape[0]
    k = torch.arange(num_frames, dtype=times.dtype, device=times.device)
    t = (times[:, None] - dt * k).reshape(-1)
    ids = clip_ids[:, None].expand(n, num_frames).reshape(-1)
    feats = amp_features(library.sample(ids, t), spec, global_obs)
    return feats.reshape(n, num_frames, -1)


class FeatureHistory:
    """A rolling ``[N, K, F]`` window of per-frame features, newest first.

    The environment pushes each new frame after stepping and reads :meth:`window` *before* any
    reset (the terminal AMP observation); at reset it refills the reset environments with a
    reference window, so the next transition's window has no stale frames from the last episode.
    """

    def __init__(self, num_envs: int, num_frames: int, frame_dim: int, dtype: torch.dtype = torch.float32) -> None:
        """Allocate ``num_envs`` windows of ``num_frames`` x ``frame_dim`` zeros."""
        if num_frames < 1:
            raise ValueError(f"history needs at least one frame, got {num_frames}")
        self.buf = torch.zeros(num_envs, num_frames, frame_dim, dtype=dtype)

    @property
    def num_frames(self) -> int:
        """``K``."""
        return int(self.buf.shape[1])

    def push(self, frame: torch.Tensor) -> None:
        """Shift every window by one and put ``frame [N, F]`` in front."""
        self.buf = torch.cat((frame[:, None].to(self.buf.dtype), self.buf[:, :-1]), dim=1)

    def refill(self, env_ids: torch.Tensor, frames: torch.Tensor) -> None:
        """Overwrite the windows of ``env_ids [n]`` with ``frames [n, K, F]`` (newest first)."""
        self.buf[env_ids] = frames.to(self.buf.dtype)

    def window(self) -> torch.Tensor:
        """``[N, K * F]`` flattened windows (a copy)."""
        return self.buf.reshape(self.buf.shape[0], -1).clone()
