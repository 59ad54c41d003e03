"""GRU motion priors (sequence discriminators) over joint sequences ``[B, T, J, D]``.

- :class:`HolisticGRUPrior`: one GRU over all joints' features per frame, VIBE-style; the
  outputs are averaged over time and mapped to one logit, ``[B, 1]``.
- :class:`PerJointGRUPrior`: J independent GRU discriminators, joint ``j`` seeing only
  ``x[:, :, j]``; one logit per joint, ``[B, J]``. The J GRUs are one batched computation:
  weights are stacked ``[J, ...]`` and every step is a ``baddbmm`` over the joint axis, so
  there is a Python loop over the T time steps of the recurrence, never over joints.
- :class:`LoopedPerJointPrior`: the same maths as J separate ``nn.GRU``/``nn.Linear`` modules
  in a loop; the reference for the equality test and the speed benchmark.

``sequence_features`` turns joint positions into the per-joint features the priors read.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn


def sequence_features(pos: torch.Tensor, parents: Sequence[int] | None = None) -> torch.Tensor:
    """Per-joint features of a position sequence.

    For each joint: its position, velocity (first difference, zero at ``t = 0``), acceleration
    (second difference, zero at ``t = 0`` and ``t = 1``, where it needs a frame before the sequence;
    until 2026-12-25 ``t = 1`` held the velocity) and, with ``parents``, its offset from the
    parent joint (the parent context; a parent of ``-1`` means the origin, i.e. the root of
    root-relative positions). The explicit differences let a small GRU see jitter directly.

    Args:
        pos: ``[B, T, J, 3]`` joint positions.
        parents: ``J`` parent indices into the same joint axis, or ``None`` for no parent context.

    Returns:
        ``[B, T, J, 9]`` (position, velocity, acceleration) or ``[B, T, J, 12]`` (and the parent offset).
    """
    vel = torch.cat((torch.zeros_like(pos[:, :1]), pos[:, 1:] - pos[:, :-1]), dim=1)
    acc = torch.cat((torch.zeros_like(vel[:, :2]), vel[:, 2:] - vel[:, 1:-1]), dim=1)
    parts = [pos, vel, acc]
    if parents is not None:
        if len(parents) != pos.shape[2]:
            raise ValueError(f"parents has {len(parents)} entries for {pos.shape[2]} joints")
        idx = torch.as_tensor([max(p, 0) for p in parents], device=pos.device)
        has = torch.as_tensor([p >= 0 for p in parents], device=pos.device, dtype=pos.dtype)[:, None]
        parts.append(pos - pos[:, :, idx] * has)
    return torch.cat(parts, dim=-1)


class HolisticGRUPrior(nn.Module):
    """A GRU over the whole pose per frame: ``[B, T, J, D] -> [B, 1]`` logits."""

    def __init__(self, num_joints: int, feat_dim: int, hidden: int = 128) -> None:
        """Build the prior.

        Args:
            num_joints: J.
            feat_dim: D, features per joint.
            hidden: GRU hidden size.
        """
        super().__init__()
        self.num_joints, self.feat_dim = num_joints, feat_dim
        self.gru = nn.GRU(num_joints * feat_dim, hidden, batch_first=True)
        self.head = nn.Linear(hidden, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``[B, T, J, D]`` features -> ``[B, 1]`` logits (GRU outputs averaged over time)."""
        b, t, j, d = x.shape
        out, _ = self.gru(x.reshape(b, t, j * d))
        return self.head(out.mean(dim=1))  # type: ignore[no-any-return]


class PerJointGRUPrior(nn.Module):
    """J independent GRU discriminators run as one batched computation: ``[B, T, J, D] -> [B, J]``.

    Joint ``j`` has PyTorch-``nn.GRU`` weights ``weight_ih[j] [3H, D]``, ``weight_hh[j] [3H, H]``,
    biases ``[3H]`` (gate order r, z, n) and a linear head ``head_weight[j] [H]``, ``head_bias[j]``
    applied to its time-averaged outputs.
    """

    def __init__(self, num_joints: int, feat_dim: int, hidden: int = 32) -> None:
        """Build the prior with ``nn.GRU``/``nn.Linear``'s default initialisation.

        Args:
            num_joints: J, the number of independent discriminators.
            feat_dim: D, features per joint.
            hidden: H, hidden size of each GRU.
        """
        super().__init__()
        self.num_joints, self.feat_dim, self.hidden = num_joints, feat_dim, hidden
        j, h = num_joints, hidden
        self.weight_ih = nn.Parameter(torch.empty(j, 3 * h, feat_dim))
        self.weight_hh = nn.Parameter(torch.empty(j, 3 * h, h))
        self.bias_ih = nn.Parameter(torch.empty(j, 3 * h))
        self.bias_hh = nn.Parameter(torch.empty(j, 3 * h))
        self.head_weight = nn.Parameter(torch.empty(j, h))
        self.head_bias = nn.Parameter(torch.empty(j))
        bound = 1.0 / math.sqrt(h)
        for p in self.parameters():
            nn.init.uniform_(p, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``[B, T, J, D]`` features -> ``[B, J]`` logits, one per joint."""
        b, t, j, d = x.shape
        j0, d0 = self.num_joints, self.feat_dim
        if (j, d) != (j0, d0):
            raise ValueError(f"PerJointGRUPrior expects [B, T, {j0}, {d0}], got {tuple(x.shape)}")
        hd = self.hidden
        xj = x.permute(2, 0, 1, 3).reshape(j, b * t, d)
        # Input projections of all steps at once, r/z gates and n gate apart (slicing per step would make the
        # backward fill zero tensors); b_hh of the r and z gates is folded in (it is only ever added).
        w_ih_rz, w_ih_n = self.weight_ih[:, : 2 * hd], self.weight_ih[:, 2 * hd :]
        b_rz = (self.bias_ih[:, : 2 * hd] + self.bias_hh[:, : 2 * hd])[:, None]
        gi_rz = torch.baddbmm(b_rz, xj, w_ih_rz.transpose(1, 2)).reshape(j, b, t, -1)
        gi_n = torch.baddbmm(self.bias_ih[:, None, 2 * hd :], xj, w_ih_n.transpose(1, 2)).reshape(j, b, t, -1)
        w_rz = self.weight_hh[:, : 2 * hd].transpose(1, 2)
        w_n = self.weight_hh[:, 2 * hd :].transpose(1, 2)
        b_n = self.bias_hh[:, None, 2 * hd :]
        h = x.new_zeros(j, b, hd)
        acc = torch.zeros_like(h)
        # unbind once: indexing gi[:, :, k] per step would make backward fill a full-size zero tensor T times.
        for gi_rz_k, gi_n_k in zip(gi_rz.unbind(2), gi_n.unbind(2), strict=True):
            r, z = torch.sigmoid(torch.baddbmm(gi_rz_k, h, w_rz)).chunk(2, dim=-1)
            n = torch.tanh(torch.addcmul(gi_n_k, r, torch.baddbmm(b_n, h, w_n)))
            h = torch.lerp(n, h, z)  # (1 - z) n + z h
            acc = acc + h
        pooled = acc / t
        return torch.einsum("jbh,jh->bj", pooled, self.head_weight) + self.head_bias

    @torch.no_grad()
    def load_from_modules(self, grus: Sequence[nn.GRU], heads: Sequence[nn.Linear]) -> None:
        """Copy the weights of J single-layer ``nn.GRU``s and ``nn.Linear(H, 1)`` heads into the stack."""
        for j, (g, lin) in enumerate(zip(grus, heads, strict=True)):
            for src, dst in (("weight_ih_l0", self.weight_ih), ("weight_hh_l0", self.weight_hh),
                             ("bias_ih_l0", self.bias_ih), ("bias_hh_l0", self.bias_hh)):  # fmt: skip
                dst[j].copy_(getattr(g, src))
            self.head_weight[j].copy_(lin.weight[0])
            self.head_bias[j].copy_(lin.bias[0])


class LoopedPerJointPrior(nn.Module):
    """Reference: the per-joint prior as a Python loop over J ``nn.GRU`` + ``nn.Linear`` modules."""

    def __init__(self, num_joints: int, feat_dim: int, hidden: int = 32) -> None:
        """Build J separate GRUs and heads (see :class:`PerJointGRUPrior`)."""
        super().__init__()
        self.grus = nn.ModuleList(nn.GRU(feat_dim, hidden, batch_first=True) for _ in range(num_joints))
        self.heads = nn.ModuleList(nn.Linear(hidden, 1) for _ in range(num_joints))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``[B, T, J, D]`` -> ``[B, J]`` logits, one module call per joint."""
        cols = []
        for j, (g, lin) in enumerate(zip(self.grus, self.heads, strict=True)):
            out, _ = g(x[:, :, j])
            cols.append(lin(out.mean(dim=1)))
        return torch.cat(cols, dim=1)
