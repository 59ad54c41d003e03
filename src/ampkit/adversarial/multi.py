"""Multi-AMP (Vollenweider et al. 2022): one discriminator per style, each with its own data.

Every style ``s`` owns a :class:`~ampkit.adversarial.networks.Discriminator` (with its own
feature normaliser), a replay buffer of the policy's features recorded *while style s was
commanded*, and its own optimiser. An environment commanded to style ``s`` is rewarded by
discriminator ``s`` alone. A style without reference data (a "data-free" skill) has no
discriminator: its style reward is 0, and it learns from its task reward only.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import torch
from torch import nn

from ampkit.adversarial.networks import Discriminator
from ampkit.adversarial.objective import discriminator_objective
from ampkit.adversarial.replay import FeatureReplayBuffer
from ampkit.adversarial.rewards import style_reward
from ampkit.errors import ConfigError


class MultiStylePrior(nn.Module):
    """``N`` style priors behind one reward and one update call."""

    def __init__(
        self,
        input_dim: int,
        has_data: Sequence[bool],
        hidden: Sequence[int] = (1024, 512),
        learning_rate: float = 1e-4,
        replay_capacity: int = 100_000,
    ) -> None:
        """Build one discriminator (and optimiser and replay buffer) per style with data.

        Args:
            input_dim: length of a flattened feature window.
            has_data: per style, whether it has reference motion (False: data-free skill).
            hidden: discriminator hidden widths.
            learning_rate: Adam learning rate of every discriminator (each its own optimiser).
            replay_capacity: entries per style's replay buffer.
        """
        super().__init__()
        if not has_data:
            raise ConfigError("MultiStylePrior needs at least one style (has_data is empty)")
        self.has_data = tuple(bool(h) for h in has_data)
        self.discs = nn.ModuleDict({str(s): Discriminator(input_dim, hidden) for s, h in enumerate(self.has_data) if h})
        self.optimizers = {k: torch.optim.Adam(d.parameters(), lr=learning_rate) for k, d in self.discs.items()}
        self.replays = {k: FeatureReplayBuffer(replay_capacity, input_dim) for k in self.discs}

    @property
    def num_styles(self) -> int:
        """Number of styles, data-free ones included."""
        return len(self.has_data)

    def disc(self, style: int) -> Discriminator | None:
        """Style ``style``'s discriminator, or None for a data-free style."""
        return cast(Discriminator, self.discs[str(style)]) if self.has_data[style] else None

    @torch.no_grad()
    def reward(
        self, amp_obs: torch.Tensor, style_ids: torch.Tensor, kind: str = "lsgan", scale: float = 2.0
    ) -> torch.Tensor:
        """Style reward from each environment's commanded style.

        Args:
            amp_obs: ``[N, D]`` policy feature windows.
            style_ids: ``[N]`` long, the style each environment was commanded.
            kind: reward shaping (see :func:`ampkit.adversarial.rewards.style_reward`).
            scale: reward scale.

        Returns:
            ``[N]`` rewards; 0 for data-free styles. The loop runs over styles, not envs.
        """
        out = torch.zeros(amp_obs.shape[0], dtype=amp_obs.dtype)
        for key, disc in self.discs.items():
            mask = style_ids == int(key)
            if mask.any():
                out[mask] = style_reward(disc(amp_obs[mask]), kind, scale).to(out.dtype)
        return out

    def state(self) -> dict[str, object]:
        """Discriminators, optimisers and replay buffers, for checkpoints."""
        return {
            "discs": self.discs.state_dict(),
            "optimizers": {k: o.state_dict() for k, o in self.optimizers.items()},
            "replays": {k: {"data": b.data, "head": b.head, "size": b.size} for k, b in self.replays.items()},
        }

    def load_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state`'s output."""
        self.discs.load_state_dict(state["discs"])
        for k, o in self.optimizers.items():
            o.load_state_dict(state["optimizers"][k])
        for k, b in self.replays.items():
            rep = state["replays"][k]
            b.data.copy_(rep["data"])
            b.head, b.size = int(rep["head"]), int(rep["size"])

    def record(self, amp_obs: torch.Tensor, style_ids: torch.Tensor) -> None:
        """Add policy features to the replay buffer of the style they were produced under."""
        for key, buf in self.replays.items():
            mask = style_ids == int(key)
            if mask.any():
                buf.add(amp_obs[mask])

    @torch.no_grad()
    def update_normalizers(
        self, real: dict[int, torch.Tensor], fake: torch.Tensor, fake_style_ids: torch.Tensor
    ) -> None:
        """Update each style's feature normaliser with its reference and its policy windows."""
        for key, module in self.discs.items():
            s = int(key)
            if s in real:
                cast(Discriminator, module).normalizer.update(torch.cat((real[s], fake[fake_style_ids == s])))

    def update(
        self,
        real: dict[int, torch.Tensor],
        fake: torch.Tensor,
        fake_style_ids: torch.Tensor,
        replay_fraction: float = 0.5,
        generator: torch.Generator | None = None,
        **objective: float | str,
    ) -> dict[str, float]:
        """One optimiser step of each discriminator that has fresh samples of its style.

        Normalisers are not touched here (see :meth:`update_normalizers`, once per iteration).

        Args:
            real: ``{style: [B_s, D]}`` reference windows of each style with data.
            fake: ``[M, D]`` fresh policy windows.
            fake_style_ids: ``[M]`` the style commanded when each window was produced.
            replay_fraction: share of each style's negatives drawn from its replay buffer.
            generator: random source for replay sampling.
            **objective: keyword arguments of :func:`discriminator_objective` (``loss``,
                ``grad_penalty``, ``logit_reg``, ``weight_decay``).

        Returns:
            Stats keyed ``style{s}/...`` for every updated style.
        """
        stats: dict[str, float] = {}
        for key, module in self.discs.items():
            s = int(key)
            disc = cast(Discriminator, module)
            fresh = fake[fake_style_ids == s]
            if s not in real or fresh.shape[0] == 0:
                continue
            buf = self.replays[key]
            n_old = min(int(replay_fraction * fresh.shape[0]), len(buf))
            neg = torch.cat((fresh, buf.sample(n_old, generator))) if n_old else fresh
            loss, st = discriminator_objective(disc, real[s], neg, generator=generator, **objective)  # type: ignore[arg-type]
            opt = self.optimizers[key]
            opt.zero_grad()
            loss.backward()
            opt.step()
            stats.update({f"style{s}/{k.split('/')[-1]}": v for k, v in st.items()})
        return stats
