"""The pose-lifting data set: 3D joint windows from the shipped mocap, seen by random cameras.

A *window* is ``T`` frames at a fixed rate, sampled from a clip through the motion layer's FK
(``MotionLibrary.sample(...).body_pos``; humanoid: 15 bodies). Positions are made
root-relative (the root body is dropped: 14 joints) and, optionally, mirrored left/right.
A random virtual camera per window (azimuth uniform, small elevation, a few metres away,
static over the window) gives camera-frame 3D targets ``R (p_t - root_t)`` and perspective 2D
keypoints in pixels; detector-like noise adds per-frame Gaussian pixel noise and occasional
outliers. The model input is the noisy 2D, centred at the noisy root keypoint and divided by
``focal / nominal_distance`` (about metres).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from ampkit.motion.library import MotionLibrary

# Humanoid body order: root, chest, neck, r_hip, r_knee, r_ankle, r_shoulder, r_elbow, r_wrist,
# l_hip, l_knee, l_ankle, l_shoulder, l_elbow, l_wrist. Mirroring swaps right (3..8) and left (9..14).
_MIRROR = (0, 1, 2, 9, 10, 11, 12, 13, 14, 3, 4, 5, 6, 7, 8)


def joint_parents(parents: Sequence[int]) -> tuple[int, ...]:
    """Parents of the non-root joints (bodies 1..) indexed among themselves; children of the root get ``-1``."""
    return tuple(p - 1 if p > 0 else -1 for p in parents[1:])


def sample_bodies(
    lib: MotionLibrary, n: int, frames: int, fps: float, generator: torch.Generator, mirror: bool = True
) -> torch.Tensor:
    """``[n, frames, nbody, 3]`` float64 world body positions of ``n`` random windows at ``fps``.

    Clips are drawn by the library's weights, start times uniformly; non-looping clips clamp
    at their end. With ``mirror``, about half of the windows are reflected (y -> -y, left <-> right).
    """
    ids = lib.sample_clips(n, generator=generator)
    start = lib.sample_times(ids, generator=generator)
    times = start[:, None] + torch.arange(frames, dtype=torch.float64) / fps
    s = lib.sample(ids.repeat_interleave(frames), times.reshape(-1))
    pos = s.body_pos.reshape(n, frames, -1, 3).to(torch.float64)
    if mirror:
        flip = torch.rand(n, generator=generator) < 0.5
        m = pos[:, :, list(_MIRROR)] * torch.tensor([1.0, -1.0, 1.0], dtype=pos.dtype)
        pos = torch.where(flip[:, None, None, None], m, pos)
    return pos


@dataclass(frozen=True)
class CameraNoise:
    """Virtual cameras and detector noise."""

    focal: float = 1000.0
    """Focal length in pixels."""
    distance: tuple[float, float] = (4.0, 5.5)
    """Range of camera-to-root distances in metres."""
    elevation_deg: tuple[float, float] = (-5.0, 25.0)
    """Range of camera elevations above the root, degrees."""
    noise_px: float = 4.0
    """Per-frame Gaussian keypoint noise, pixels (standard deviation)."""
    outlier_prob: float = 0.03
    """Probability that a keypoint in a frame is an outlier."""
    outlier_px: float = 60.0
    """Outliers are displaced uniformly within +-this many pixels."""


def random_cameras(n: int, cam: CameraNoise, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """``(R [n, 3, 3] world-to-camera rotations, offset [n, 3] camera position relative to the first root)``.

    Camera axes: x right, y down, z forward (looking at the root of the window's first frame).
    """
    az = torch.rand(n, generator=generator, dtype=torch.float64) * 2 * torch.pi
    lo, hi = cam.elevation_deg
    el = torch.deg2rad(lo + (hi - lo) * torch.rand(n, generator=generator, dtype=torch.float64))
    d0, d1 = cam.distance
    dist = d0 + (d1 - d0) * torch.rand(n, generator=generator, dtype=torch.float64)
    back = torch.stack((el.cos() * az.cos(), el.cos() * az.sin(), el.sin()), dim=-1)
    fwd = -back
    up = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).expand_as(fwd)
    right = torch.linalg.cross(fwd, up)
    right = right / right.norm(dim=-1, keepdim=True)
    down = torch.linalg.cross(fwd, right)
    return torch.stack((right, down, fwd), dim=-2), dist[:, None] * back


def observe(
    rel: torch.Tensor, root: torch.Tensor, cam: CameraNoise, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Camera-frame targets and noisy normalised 2D inputs of root-relative windows.

    Args:
        rel: ``[n, T, J, 3]`` root-relative joint positions (world axes).
        root: ``[n, T, 3]`` root trajectory relative to the first frame's root (world axes).
        cam: camera and noise settings.
        generator: random source.

    Returns:
        ``(target [n, T, J, 3] float32 camera-frame root-relative 3D, inputs [n, T, J, 2] float32)``.
    """
    rel = rel.to(torch.float64)
    n, t, j, _ = rel.shape
    rot, offset = random_cameras(n, cam, generator)
    target = torch.einsum("nij,ntkj->ntki", rot, rel)
    # Points (root first) relative to the camera, in camera axes.
    shift = (root.to(torch.float64) - offset[:, None])[:, :, None]
    pts = torch.cat((torch.zeros_like(rel[:, :, :1]), rel), dim=2) + shift
    cam_pts = torch.einsum("nij,ntkj->ntki", rot, pts)
    px = cam.focal * cam_pts[..., :2] / cam_pts[..., 2:].clamp_min(0.5)
    px = px + cam.noise_px * torch.randn(px.shape, generator=generator, dtype=torch.float64)
    out = torch.rand(px.shape[:-1], generator=generator, dtype=torch.float64) < cam.outlier_prob
    jump = (2 * torch.rand(px.shape, generator=generator, dtype=torch.float64) - 1) * cam.outlier_px
    px = px + out[..., None] * jump
    nominal = 0.5 * (cam.distance[0] + cam.distance[1])
    inputs = (px[:, :, 1:] - px[:, :, :1]) * (nominal / cam.focal)
    return target.float(), inputs.float()


def lifting_set(
    lib: MotionLibrary, n: int, frames: int, fps: float, cam: CameraNoise, seed: int, mirror: bool = True
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(target [n, T, J, 3], inputs [n, T, J, 2])`` for ``n`` random windows of ``lib`` (see module doc)."""
    g = torch.Generator().manual_seed(seed)
    pos = sample_bodies(lib, n, frames, fps, g, mirror)
    return observe(pos[:, :, 1:] - pos[:, :, :1], pos[:, :, 0] - pos[:, :1, 0], cam, g)
