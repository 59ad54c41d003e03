"""A bank of reference feature windows, refreshed slice by slice, so the discriminator draws them cheaply.

Sampling a reference window means forward kinematics, slerp and finite-difference velocities on
the motion library for every frame of it; an iteration of AMP training draws many thousands
(the normaliser's batch and every discriminator step's). The bank holds ``size`` windows per style
in ``slices`` equal slices. Each iteration rewrites the oldest slice with fresh windows drawn at
uniform random clip times (:meth:`refresh`), so a window lives ``slices`` iterations; the batches
are drawn from the whole bank with replacement. A slice's contents are a pure function of the
bank's seed and the write's running number, so a checkpoint stores only those numbers and a
resumed bank is rebuilt bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from ampkit.errors import ConfigError

GeneratorSampler = Callable[[int, torch.Generator], dict[int, torch.Tensor]]
"""``(n, generator) -> {style: [n, D]}``: fresh reference windows drawn with ``generator``."""


class ReferenceBank:
    """``size`` reference windows per style, ``slices`` slices of them rewritten in turn."""

    def __init__(self, sample: GeneratorSampler, size: int, slices: int, seed: int) -> None:
        """Fill every slice.

        Args:
            sample: draws fresh windows of every style with data, from the given generator.
            size: windows per style (a multiple of ``slices``).
            slices: slices rewritten one per :meth:`refresh`; a window lives this many refreshes.
            seed: with a write's number, seeds the generator of that write.
        """
        if slices < 1 or size < slices or size % slices:
            raise ConfigError(f"amp.reference_bank = {size} must be a positive multiple of its {slices} slices")
        self._sample = sample
        self.size, self.slices, self.seed = size, slices, seed
        self.slice_size = size // slices
        self.writes = [-1] * slices
        """The running number of the write that filled each slice."""
        self.count = 0
        """Writes so far."""
        first = self._draw(0)
        self.data = {s: torch.empty(size, *x.shape[1:], dtype=x.dtype) for s, x in first.items()}
        self._store(0, 0, first)
        for _ in range(1, slices):
            self.refresh()

    def _draw(self, count: int) -> dict[int, torch.Tensor]:
        gen = torch.Generator().manual_seed(self.seed * 1_000_003 + count)
        return self._sample(self.slice_size, gen)

    def _store(self, j: int, count: int, windows: dict[int, torch.Tensor]) -> None:
        lo = j * self.slice_size
        for s, x in windows.items():
            self.data[s][lo : lo + self.slice_size] = x
        self.writes[j] = count
        self.count = max(self.count, count + 1)

    def refresh(self) -> None:
        """Rewrite the oldest slice with fresh windows."""
        count = self.count
        self._store(count % self.slices, count, self._draw(count))

    def sample(self, n: int, generator: torch.Generator | None = None) -> dict[int, torch.Tensor]:
        """``{style: [n, D]}`` windows drawn uniformly with replacement (the same rows of every style)."""
        idx = torch.randint(0, self.size, (n,), generator=generator)
        return {s: x[idx] for s, x in self.data.items()}

    def state_dict(self) -> dict[str, torch.Tensor | int]:
        """The write numbers that rebuild the bank (not the windows themselves)."""
        return {"writes": torch.tensor(self.writes), "count": self.count}

    def load_state_dict(self, state: dict[str, torch.Tensor | int]) -> None:
        """Rebuild the slices that :meth:`state_dict` describes (a bank of the same size, slices and seed)."""
        writes = state["writes"]
        assert isinstance(writes, torch.Tensor)
        if writes.numel() != self.slices:
            raise ConfigError(f"reference bank state has {writes.numel()} slices, this bank {self.slices}")
        for j, count in enumerate(writes.tolist()):
            if self.writes[j] != count:
                self._store(j, count, self._draw(count))
        self.count = int(state["count"])
