"""Reference-state starts weighted towards the clip phases where episodes fail.

Uniform reference-state initialisation (RSI) starts as many episodes in a clip's easy phases (standing,
a crouch) as in its hard ones (a take-off, a landing, a kick). :class:`AdaptiveStarts` cuts each clip
into bins of ``bin_seconds``, keeps per bin an exponential moving average of the fall rate of the
episodes that started there, and draws start times from a mix of the uniform distribution and one
proportional to those rates (times each bin's share of the clip's time), smoothed backwards so that the
bins just before a hard one are drawn too (starting a moment before the hard part gives the policy the
run-up). This is the adaptive
sampling that motion-tracking work uses (BeyondMimic's bins of failure rates); here a failure is a
fall that ends the episode, the only judgement the environment has without a discriminator.

All operations are batched tensor code; the state (the rates) goes into checkpoints for exact resume.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ampkit.errors import ConfigError


@dataclass(frozen=True)
class AdaptiveStartConfig:
    """How reference-state starts are weighted by the fall rate per clip phase."""

    bin_seconds: float = 0.1
    """Width of a phase bin (s); each clip has ``ceil(duration / bin_seconds)`` bins."""
    uniform: float = 0.3
    """Share of the draw that stays uniform over the clip (1: plain RSI, 0: by fall rate alone)."""
    decay: float = 0.99
    """Per update, the weight of a bin's old fall rate in its moving average (one update per step that
    ends episodes started in that bin)."""
    lookback: float = 0.5
    """The smoothing kernel: bin ``b`` also gets ``lookback**k`` of the rate of bin ``b + k`` (k = 1 to
    ``lookback_bins``), so that starts fall a little before a hard phase."""
    lookback_bins: int = 3
    """How many bins ahead a bin's weight looks."""

    def __post_init__(self) -> None:
        if not self.bin_seconds > 0:
            raise ConfigError(f"adaptive_starts.bin_seconds={self.bin_seconds}: must be positive (0.1 s by default)")
        if not 0.0 <= self.uniform <= 1.0:
            raise ConfigError(f"adaptive_starts.uniform={self.uniform}: must lie in [0, 1]")
        if not 0.0 <= self.decay < 1.0:
            raise ConfigError(f"adaptive_starts.decay={self.decay}: must lie in [0, 1)")
        if not 0.0 <= self.lookback <= 1.0 or self.lookback_bins < 0:
            raise ConfigError("adaptive_starts.lookback must lie in [0, 1] and lookback_bins be >= 0")


def smoothed_weights(
    rates: torch.Tensor, valid: torch.Tensor, loop: torch.Tensor, lookback: float, k: int
) -> torch.Tensor:
    """``w[c, b] = sum_{j=0..k} lookback**j * rates[c, b + j]`` over each clip's own bins.

    Args:
        rates: ``[C, B]`` fall rate per clip and bin (0 where ``valid`` is False).
        valid: ``[C, B]`` which bins exist (clip ``c`` has ``valid[c].sum()`` of them, the first ones).
        loop: ``[C]`` bool; a looping clip's bins wrap around, another clip's stop at its end.
        lookback: kernel decay per bin.
        k: kernel length in bins beyond ``b`` itself.

    Returns:
        ``[C, B]`` weights, 0 on invalid bins.
    """
    n = valid.sum(dim=1, keepdim=True)  # [C, 1] bins per clip
    b = torch.arange(rates.shape[1], device=rates.device)
    out = torch.zeros_like(rates)
    for j in range(k + 1):
        idx = b[None, :] + j  # [1, B] -> [C, B]
        wrapped = torch.where(loop[:, None], idx % n, idx)
        inside = wrapped < n
        gathered = rates.gather(1, wrapped.clamp(max=rates.shape[1] - 1).expand_as(rates))
        out += (lookback**j) * torch.where(inside, gathered, torch.zeros_like(gathered))
    return out * valid


class AdaptiveStarts:
    """Start times per clip drawn by the recent fall rate of episodes started at each phase."""

    def __init__(self, durations: torch.Tensor, loop: torch.Tensor, cfg: AdaptiveStartConfig) -> None:
        """``durations [C]`` seconds and ``loop [C]`` bool of the library's clips."""
        self.cfg = cfg
        self.durations = durations.to(torch.float64)
        self.loop = loop.bool()
        self.num_bins = torch.tensor([max(1, math.ceil(float(d) / cfg.bin_seconds - 1e-6)) for d in self.durations])
        self.valid = torch.arange(int(self.num_bins.max()))[None, :] < self.num_bins[:, None]  # [C, B]
        self.rates = torch.zeros(self.valid.shape, dtype=torch.float64)
        # a bin's share of the uniform part is its share of the clip's time (the last bin may be partial)
        left = self.durations[:, None] - torch.arange(self.valid.shape[1])[None, :] * cfg.bin_seconds
        width = left.clamp(min=0.0, max=cfg.bin_seconds) * self.valid
        self.uniform = width / width.sum(dim=1, keepdim=True)  # [C, B]

    def bins(self, clips: torch.Tensor, times: torch.Tensor) -> torch.Tensor:
        """``[n]`` bin index of start ``times [n]`` (s) in ``clips [n]``."""
        b = torch.floor(times.to(torch.float64) / self.cfg.bin_seconds).long()
        return torch.minimum(b.clamp(min=0), self.num_bins[clips] - 1)

    def record(self, clips: torch.Tensor, start_times: torch.Tensor, fell: torch.Tensor) -> None:
        """Fold ended episodes (their ``clips [n]``, ``start_times [n]`` and whether they ``fell [n]``) in.

        Every bin that some of them started in moves towards their fall rate:
        ``r <- decay * r + (1 - decay) * mean(fell)``.
        """
        if clips.numel() == 0:
            return
        flat = clips * self.rates.shape[1] + self.bins(clips, start_times)
        size = self.rates.numel()
        ended = torch.bincount(flat, minlength=size).to(torch.float64)
        falls = torch.bincount(flat, weights=fell.to(torch.float64), minlength=size)
        hit = ended > 0
        r = self.rates.view(-1)
        d = self.cfg.decay
        r[hit] = d * r[hit] + (1.0 - d) * falls[hit] / ended[hit]

    def probabilities(self) -> torch.Tensor:
        """``[C, B]`` start probability per bin of each clip (each valid row sums to 1)."""
        c = self.cfg
        # a rate is per episode started in the bin: weighted by the bin's share of the clip's time, so that
        # equal rates everywhere give uniform starts (a short last bin would otherwise draw a full bin's share)
        # and divided by the kernel's mass inside the clip: a non-looping clip's last bins look ahead over fewer
        # bins, and equal rates must still give them their share
        k = c.lookback_bins
        mass = smoothed_weights(self.valid.to(self.rates.dtype), self.valid, self.loop, c.lookback, k)
        w = smoothed_weights(self.rates, self.valid, self.loop, c.lookback, k) / mass.clamp_min(1e-300) * self.uniform
        total = w.sum(dim=1, keepdim=True)
        by_fall = torch.where(total > 0, w / total.clamp_min(1e-300), self.uniform)  # no falls yet: uniform
        return c.uniform * self.uniform + (1.0 - c.uniform) * by_fall

    def sample_times(self, clips: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """``[n]`` start times (s, float64) for ``clips [n]``: a bin by :meth:`probabilities`, uniform inside it."""
        p = self.probabilities()[clips]  # [n, B]
        b = torch.multinomial(p, 1, generator=generator).squeeze(1)
        lo = b.to(torch.float64) * self.cfg.bin_seconds
        hi = torch.minimum(lo + self.cfg.bin_seconds, self.durations[clips])
        u = torch.rand(clips.shape, dtype=torch.float64, generator=generator)
        return torch.minimum(lo + u * (hi - lo), torch.nextafter(hi, torch.zeros_like(hi)))

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The fall rates (all the state there is)."""
        return {"rates": self.rates.clone()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`state_dict` output from a sampler over the same clips and bins."""
        if state["rates"].shape != self.rates.shape:
            raise ConfigError(
                f"adaptive-start rates of shape {list(state['rates'].shape)} do not fit these clips' bins "
                f"{list(self.rates.shape)}: resume with the same clips and adaptive_starts.bin_seconds"
            )
        self.rates = state["rates"].clone()
