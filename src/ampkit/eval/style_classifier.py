"""Which style does a motion show? A classifier trained on reference clips only, and its confusion matrix.

For a multi-style policy the question "did command *s* produce style *s*?" must not be
answered by the policy's own discriminators, which were trained against it. This module fits
an independent softmax classifier (a small MLP on standardised feature windows) to the
reference data of each style, then reads off, for each commanded style, the fraction of the
policy's windows that it assigns to each style. Features are standardised as the style distance's
are (:func:`ampkit.eval.metrics.standardizer`): those no reference window varies are left out (the
classifier never learns a weight for them, so any movement there would decide by its random ones),
the others' spreads floored at :data:`~ampkit.eval.metrics.STD_FLOOR`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch
from torch import nn

from ampkit.eval.metrics import STD_FLOOR, standardizer
from ampkit.nn import mlp


@dataclass
class StyleClassifier:
    """A fitted classifier over feature windows."""

    net: nn.Module
    """MLP from standardised windows to style logits."""
    mean: torch.Tensor
    """``[D]`` feature means of the training data."""
    std: torch.Tensor
    """``[D]`` feature standard deviations of the training data (floored)."""
    styles: tuple[int, ...]
    """Style id of each output."""
    keep: torch.Tensor
    """``[D]`` bool: the features the classifier reads (those the reference varies)."""

    @torch.no_grad()
    def predict(self, windows: torch.Tensor) -> torch.Tensor:
        """``[n, D]`` windows -> ``[n]`` predicted style ids."""
        logits = self.net(((windows.float() - self.mean) / self.std)[:, self.keep])
        return torch.as_tensor(self.styles)[logits.argmax(-1)]


def fit_style_classifier(
    reference: Mapping[int, torch.Tensor],
    hidden: Sequence[int] = (64, 64),
    steps: int = 300,
    learning_rate: float = 3e-3,
    seed: int = 0,
    min_std: float = 1e-4,
    floor: float = STD_FLOOR,
) -> StyleClassifier:
    """Train a classifier on reference windows of each style.

    Args:
        reference: ``{style: [n_s, D]}`` reference feature windows per style (>= 2 styles).
        hidden: MLP hidden widths.
        steps: full-batch Adam steps on the cross-entropy.
        learning_rate: Adam learning rate.
        seed: initialisation seed.
        min_std: a feature whose spread over all reference windows is below it is left out.
        floor: smallest spread the rest are standardised by (features' own units).

    Returns:
        The fitted :class:`StyleClassifier`.
    """
    if len(reference) < 2:
        raise ValueError(f"a style classifier needs reference data of at least 2 styles, got {sorted(reference)}")
    styles = tuple(sorted(reference))
    x = torch.cat([reference[s] for s in styles]).float()
    y = torch.cat([torch.full((reference[s].shape[0],), i) for i, s in enumerate(styles)])
    keep, mean64, std64 = standardizer(x, min_std, floor)
    mean, std = mean64.float(), std64.float()
    if not bool(keep.any()):
        raise ValueError("no feature varies over the reference windows: nothing to tell the styles apart by")
    with torch.random.fork_rng(devices=[]):  # the seed sets this net only, not the caller's global generator
        torch.manual_seed(seed)
        net = mlp(int(keep.sum()), hidden, len(styles))
    opt = torch.optim.Adam(net.parameters(), lr=learning_rate)
    z = ((x - mean) / std)[:, keep]
    for _ in range(steps):
        loss = nn.functional.cross_entropy(net(z), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return StyleClassifier(net.eval(), mean, std, styles, keep)


def confusion_matrix(commanded: torch.Tensor, recognised: torch.Tensor, num_styles: int) -> torch.Tensor:
    """Row-normalised confusion matrix.

    Args:
        commanded: ``[n]`` commanded style of each window.
        recognised: ``[n]`` style the classifier recognised.
        num_styles: number of styles ``S``.

    Returns:
        ``[S, S]``: entry ``(i, j)`` is the fraction of windows commanded ``i`` that were
        recognised as ``j`` (a row with no windows is all zeros).
    """
    counts = torch.zeros(num_styles, num_styles, dtype=torch.float64)
    counts.index_put_(
        (commanded.long(), recognised.long()), torch.ones(commanded.shape[0], dtype=torch.float64), accumulate=True
    )
    return counts / counts.sum(-1, keepdim=True).clamp_min(1.0)
