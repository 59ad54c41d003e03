"""The batched body state that both the simulator and the motion library produce."""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch


@dataclass
class BodyState:
    """Kinematic state of ``B`` characters, world frame, z-up metres, (w, x, y, z) quaternions."""

    root_pos: torch.Tensor
    """``[B, 3]`` root link origin."""
    root_rot: torch.Tensor
    """``[B, 4]`` root link rotation."""
    root_lin_vel: torch.Tensor
    """``[B, 3]`` root linear velocity (world frame)."""
    root_ang_vel: torch.Tensor
    """``[B, 3]`` root angular velocity (world frame)."""
    dof_pos: torch.Tensor
    """``[B, ndof]`` joint coordinates: exp map (3) per ball joint, angle (1) per hinge."""
    dof_vel: torch.Tensor
    """``[B, ndof]`` joint velocities: child-frame angular velocity per ball joint, rate per hinge."""
    body_pos: torch.Tensor
    """``[B, nbody, 3]`` link frame origins."""
    body_rot: torch.Tensor
    """``[B, nbody, 4]`` link frame rotations."""

    @property
    def batch_size(self) -> int:
        """``B``."""
        return int(self.root_pos.shape[0])

    def index(self, idx: torch.Tensor | slice) -> BodyState:
        """The states of a subset of the batch."""
        return BodyState(**{f.name: getattr(self, f.name)[idx] for f in fields(self)})

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> BodyState:
        """Move or cast every tensor."""
        return BodyState(**{f.name: getattr(self, f.name).to(device=device, dtype=dtype) for f in fields(self)})

    def as_dict(self) -> dict[str, torch.Tensor]:
        """The fields by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
