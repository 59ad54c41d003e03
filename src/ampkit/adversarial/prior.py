"""The style prior: one discriminator per style (N >= 1), the one AMP code path.

Plain AMP (Peng et al. 2021) is the one-style case; Multi-AMP (Vollenweider et al. 2022) has one
discriminator per commanded style. Every style ``s`` with reference data owns a
:class:`~ampkit.adversarial.networks.Discriminator` (with its feature normaliser), an Adam optimiser
and a replay buffer of the policy's feature windows recorded *while style s was commanded*. An
environment commanded to style ``s`` is rewarded by discriminator ``s`` alone. A style without
data (a "data-free" skill) has no discriminator: its style reward is 0, and it learns from its
task reward only.

One discriminator step of style ``s`` draws ``B`` reference windows of ``s`` and ``B`` policy
windows: ``round(B * replay_fraction)`` from its replay buffer (none while it is empty) and the rest
drawn with replacement from the fresh windows made under ``s`` this iteration.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any, cast

import torch
from torch import nn

from ampkit.adversarial.config import AMPConfig
from ampkit.adversarial.networks import Discriminator
from ampkit.adversarial.objective import discriminator_objective
from ampkit.adversarial.replay import FeatureReplayBuffer
from ampkit.adversarial.rewards import style_reward
from ampkit.errors import ConfigError
from ampkit.nn import Sync, guarded_step

RealSampler = Callable[[int], dict[int, torch.Tensor]]
"""``n -> {style: [n, D]}``: fresh reference windows of every style that has data."""


def per_style_means(values: torch.Tensor, style_ids: torch.Tensor, num_styles: int, prefix: str) -> dict[str, float]:
    """Each commanded style's mean of ``values``, as ``{f"{prefix}{s}": mean}``.

    Args:
        values: ``[M]`` one number per window (a style reward, say).
        style_ids: ``[M]`` the style commanded for each window, in ``0..num_styles-1``.
        num_styles: ``S``.
        prefix: the keys' stem (``"reward/style"`` gives ``reward/style0``, ...).

    A style that no window had this time is left out, not reported as 0.
    """
    out = {}
    for s in range(num_styles):
        mask = style_ids == s
        if bool(mask.any()):
            out[f"{prefix}{s}"] = float(values[mask].mean())
    return out


class StylePrior:
    """``N`` style discriminators behind one ``update`` and one ``reward``."""

    def __init__(self, input_dim: int, cfg: AMPConfig, has_data: Sequence[bool] = (True,)) -> None:
        """Build one discriminator, optimiser and replay buffer per style with data.

        Args:
            input_dim: length of a flattened feature window.
            cfg: discriminator sizes, objective, replay and reward settings.
            has_data: per style, whether it has reference motion (False: a data-free skill).
        """
        if not has_data or not any(has_data):
            raise ConfigError(f"a style prior needs at least one style with reference data, got has_data={has_data}")
        self.cfg = cfg
        self.has_data = tuple(bool(h) for h in has_data)
        styles = [s for s, h in enumerate(self.has_data) if h]
        self.discs = nn.ModuleDict({str(s): Discriminator(input_dim, cfg.hidden) for s in styles})
        self.optimizers = {k: torch.optim.Adam(d.parameters(), lr=cfg.learning_rate) for k, d in self.discs.items()}
        self.replays = {k: FeatureReplayBuffer(cfg.replay_capacity, input_dim) for k in self.discs}

    @property
    def num_styles(self) -> int:
        """Number of styles, data-free ones included."""
        return len(self.has_data)

    @property
    def device(self) -> torch.device:
        """Where the discriminators live; windows from elsewhere (the CPU simulation, the replay) are moved here."""
        return next(self.discs.parameters()).device

    @property
    def styles(self) -> list[int]:
        """The styles that have a discriminator, in order."""
        return [int(k) for k in self.discs]

    def disc(self, style: int) -> Discriminator | None:
        """Style ``style``'s discriminator, or None for a data-free style."""
        return cast(Discriminator, self.discs[str(style)]) if self.has_data[style] else None

    def parameters(self) -> Iterator[nn.Parameter]:
        """Every discriminator's parameters."""
        return self.discs.parameters()

    def mask_constant_features(self, real: dict[int, torch.Tensor]) -> int:
        """Switch off, per style, the features its reference windows ``real[s]`` never vary; how many in all."""
        return sum(cast(Discriminator, self.discs[str(s)]).mask_constant_features(real[s]) for s in self.styles)

    def _key(self, s: int, name: str) -> str:
        """``disc/loss`` for one style, ``disc/style{s}/loss`` for several."""
        return name if self.num_styles == 1 else name.replace("disc/", f"disc/style{s}/", 1)

    def update(
        self,
        sample_real: RealSampler,
        fake: torch.Tensor,
        style_ids: torch.Tensor,
        steps: int,
        batch_size: int,
        generator: torch.Generator | None = None,
        sync: Sync | None = None,
    ) -> dict[str, float]:
        """One iteration of discriminator training on this iteration's policy windows.

        Updates each normaliser with ``len(fake)`` reference windows and the style's fresh windows,
        takes ``steps`` optimiser steps per style (batches of ``batch_size`` real and fake each), then
        adds the fresh windows to their style's replay buffer.

        Args:
            sample_real: ``n -> {style: [n, D]}`` reference windows (see :data:`RealSampler`).
            fake: ``[M, D]`` fresh policy windows.
            style_ids: ``[M]`` long, the style commanded when each window was made.
            steps: optimiser steps per style.
            batch_size: ``B``, reference and policy windows per step each.
            generator: random source of fresh/replay draws (and WGAN-GP interpolation).
            sync: several processes' collectives: each process draws its own batches, normalisers merge
                every process's windows and gradients are averaged, so all discriminators stay equal. A
                process that has no windows of a style others have contributes zero gradients.

        Returns:
            Means over the steps taken of the objective's statistics (:meth:`_key` names), and
            ``disc/skipped_steps``: steps not taken because the loss or a gradient was not finite
            (:func:`ampkit.nn.guarded_step`; present only when some were).
        """
        c = self.cfg
        dev = self.device
        pools = {s: fake[style_ids == s] if self.num_styles > 1 else fake for s in self.styles}
        with torch.no_grad():
            real0 = sample_real(fake.shape[0])
            for s in self.styles:
                cast(Discriminator, self.discs[str(s)]).normalizer.update(torch.cat((real0[s], pools[s])), sync)
        present = {s: pools[s].shape[0] > 0 for s in self.styles}
        if sync is not None and self.num_styles > 1:  # a style any process has is trained by all of them
            counts = sync.sum(torch.tensor([float(present[s]) for s in self.styles]))
            present = {s: bool(counts[i] > 0) for i, s in enumerate(self.styles)}
        sums: dict[str, float] = {}
        skipped: dict[str, float] = {}
        taken: dict[int, int] = {}  # steps taken per style: the means are over those
        style_of: dict[str, int] = {}
        for _ in range(steps):
            real = sample_real(batch_size)
            for s in self.styles:
                pool, buf = pools[s], self.replays[str(s)]
                disc = cast(Discriminator, self.discs[str(s)])
                if not present[s]:
                    continue  # not commanded this iteration
                if pool.shape[0] == 0:  # only other processes have this style: add zero gradients to theirs
                    zero = sum((p.sum() * 0.0 for p in disc.parameters()), torch.zeros((), device=dev))
                    guarded_step(self.optimizers[str(s)], zero, disc.parameters(), None, sync)
                    continue
                n_rep = int(round(batch_size * c.replay_fraction)) if len(buf) else 0
                neg = pool[torch.randint(0, pool.shape[0], (batch_size - n_rep,), generator=generator)]
                if n_rep:
                    neg = torch.cat((neg, buf.sample(n_rep, generator=generator)))
                loss, stats = discriminator_objective(
                    disc, real[s].to(dev), neg.to(dev), c.loss, c.grad_penalty, c.logit_reg, c.weight_decay,
                    generator=generator,
                )  # fmt: skip
                if not guarded_step(self.optimizers[str(s)], loss, disc.parameters(), None, sync):
                    key = self._key(s, "disc/skipped_steps")
                    skipped[key] = skipped.get(key, 0.0) + 1.0
                    continue
                taken[s] = taken.get(s, 0) + 1
                for k, v in stats.items():
                    key = self._key(s, k)
                    sums[key] = sums.get(key, 0.0) + v
                    style_of[key] = s
        for s in self.styles:
            self.replays[str(s)].add(pools[s])
        return {**{k: v / taken[style_of[k]] for k, v in sums.items()}, **skipped}

    @torch.no_grad()
    def reward(self, amp_obs: torch.Tensor, style_ids: torch.Tensor) -> torch.Tensor:
        """Style reward (``cfg.reward_kind``, times ``cfg.reward_scale``) from each window's commanded style.

        Args:
            amp_obs: ``[N, D]`` policy feature windows.
            style_ids: ``[N]`` long, the style each window was made under.

        Returns:
            ``[N]`` rewards; 0 for data-free styles.
        """
        c = self.cfg
        x = amp_obs.to(self.device)
        if self.num_styles == 1:
            r = style_reward(cast(Discriminator, self.discs["0"])(x), c.reward_kind, c.reward_scale)
            return r.to(amp_obs.device)
        out = torch.zeros(amp_obs.shape[0], dtype=amp_obs.dtype)
        for s in self.styles:
            mask = style_ids == s
            if mask.any():
                d = cast(Discriminator, self.discs[str(s)])
                out[mask] = style_reward(d(x[mask.to(x.device)]), c.reward_kind, c.reward_scale).to(out)
        return out.to(amp_obs.device)

    def state_dict(self) -> dict[str, Any]:
        """Discriminators (with normalisers), optimisers and replay buffers, for checkpoints."""
        return {
            "discs": self.discs.state_dict(),
            "optimizers": {k: o.state_dict() for k, o in self.optimizers.items()},
            "replays": {k: b.state_dict() for k, b in self.replays.items()},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output into a prior built with the same styles and sizes."""
        self.discs.load_state_dict(state["discs"])
        for k, o in self.optimizers.items():
            o.load_state_dict(state["optimizers"][k])
        for k, b in self.replays.items():
            b.load_state_dict(state["replays"][k])
