"""A ring buffer of policy AMP features, the discriminator's replayed negatives."""

from __future__ import annotations

import torch


class FeatureReplayBuffer:
    """Fixed-capacity FIFO of ``[dim]`` feature vectors with uniform sampling."""

    def __init__(self, capacity: int, dim: int, dtype: torch.dtype = torch.float32) -> None:
        """Allocate ``capacity`` slots of ``dim`` features."""
        if capacity <= 0:
            raise ValueError(f"replay capacity must be positive, got {capacity}")
        self.capacity = capacity
        self.data = torch.zeros(capacity, dim, dtype=dtype)
        self.head = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, x: torch.Tensor) -> None:
        """Append a batch ``[B, dim]``, overwriting the oldest entries when full (keeps the last ``capacity``)."""
        x = x.detach().reshape(-1, self.data.shape[1]).to(self.data.dtype)
        if x.shape[0] >= self.capacity:
            x = x[-self.capacity :]
        n = x.shape[0]
        idx = (self.head + torch.arange(n)) % self.capacity
        self.data[idx] = x
        self.head = (self.head + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``[n, dim]`` entries drawn uniformly with replacement from what is stored."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = torch.randint(0, self.size, (n,), generator=generator)
        return self.data[idx]

    def state_dict(self) -> dict[str, torch.Tensor | int]:
        """The stored entries and the ring position, for checkpoints."""
        return {"data": self.data, "head": self.head, "size": self.size}

    def load_state_dict(self, state: dict[str, torch.Tensor | int]) -> None:
        """Restore :meth:`state_dict` output into a buffer of the same capacity and width."""
        data = state["data"]
        assert isinstance(data, torch.Tensor)
        self.data.copy_(data)
        self.head, self.size = int(state["head"]), int(state["size"])
