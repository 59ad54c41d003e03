"""The one-hot style command of multi-style environments: drawn at reset, switched at random mid-episode."""

from __future__ import annotations

import torch
from torch import nn

from ampkit.errors import ConfigError


class StyleCommand:
    """Per-environment style commands as one-hot vectors, switched at random mid-episode."""

    def __init__(
        self, num_envs: int, num_styles: int, switch_prob: float = 0.0, generator: torch.Generator | None = None
    ) -> None:
        """Draw an initial style for every environment.

        Args:
            num_envs: ``N``.
            num_styles: number of styles.
            switch_prob: per control step, the probability that an env's command is redrawn
                (uniformly over all styles), so transitions between styles are learned.
            generator: random source.
        """
        if not 0.0 <= switch_prob <= 1.0:
            raise ConfigError(f"switch_prob = {switch_prob}: must be a probability in [0, 1]")
        self.num_styles = num_styles
        self.switch_prob = switch_prob
        self.generator = generator
        self.ids = torch.randint(num_styles, (num_envs,), generator=generator)
        self.forced: int | None = None
        """A style that every environment is held to (evaluation), or None."""

    def force(self, style: int | None) -> None:
        """Hold every environment to ``style`` from now on, resets and switches included (None: free again)."""
        if style is not None and not 0 <= style < self.num_styles:
            raise ConfigError(f"style {style} is out of range: this environment has {self.num_styles} styles")
        self.forced = style
        if style is not None:
            self.ids[:] = style

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The commands and the forced style (-1: none), for exact resume; the generator belongs to its owner."""
        return {"ids": self.ids.clone(), "forced": torch.tensor(-1 if self.forced is None else self.forced)}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`state_dict` output into a command of the same size."""
        if state["ids"].shape != self.ids.shape:
            have, want = tuple(state["ids"].shape), tuple(self.ids.shape)
            raise ConfigError(f"style command state holds {have} commands, this one {want}")
        self.ids = state["ids"].clone()
        forced = int(state["forced"])
        self.forced = None if forced < 0 else forced

    def one_hot(self) -> torch.Tensor:
        """``[N, num_styles]`` float one-hot commands (appended to the policy observation)."""
        return nn.functional.one_hot(self.ids, self.num_styles).float()

    def reset(self, env_ids: torch.Tensor) -> None:
        """Draw fresh commands for the environments ``env_ids`` (the forced style, if one is set)."""
        self.ids[env_ids] = torch.randint(self.num_styles, (int(env_ids.numel()),), generator=self.generator)
        if self.forced is not None:
            self.ids[env_ids] = self.forced

    def step(self) -> torch.Tensor:
        """Redraw each command with probability ``switch_prob``; returns the ``[N]`` bool mask redrawn.

        Nothing is drawn (and nothing switches) while a style is forced or ``switch_prob`` is 0.
        """
        if self.forced is not None or self.switch_prob == 0.0:
            return torch.zeros(self.ids.shape, dtype=torch.bool)
        redraw = torch.rand(self.ids.shape, generator=self.generator) < self.switch_prob
        if redraw.any():
            self.reset(redraw.nonzero().squeeze(-1))
        return redraw
