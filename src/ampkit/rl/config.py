"""The PPO config: the one description of PPO's settings, read by the update and by the trainer."""

from __future__ import annotations

from dataclasses import dataclass

from ampkit.errors import require


@dataclass(frozen=True)
class PPOConfig:
    """Policy optimisation (PPO) and the actor-critic."""

    learning_rate: float = 3e-4
    """Adam step size of the policy and value networks (their own optimiser)."""
    gamma: float = 0.99
    """Discount (0.99 for tasks; 0.95 for single-clip imitation)."""
    lam: float = 0.95
    """GAE lambda."""
    clip: float = 0.2
    """Surrogate ratio clip range."""
    value_clip: float | None = 0.2
    """Value prediction clip range around the old values; None turns value clipping off."""
    value_coef: float = 1.0
    """Weight of the value loss."""
    entropy_coef: float = 0.0
    """Weight of the entropy bonus."""
    epochs: int = 5
    """Passes over each rollout."""
    minibatches: int = 4
    """Minibatches per pass."""
    max_grad_norm: float = 1.0
    """Global gradient-norm clip of the policy update."""
    target_kl: float | None = None
    """If set, the learning rate adapts to hold the approximate KL near this value."""
    actor_hidden: tuple[int, ...] = (1024, 512)
    """Actor MLP widths."""
    critic_hidden: tuple[int, ...] = (1024, 512)
    """Critic MLP widths."""
    init_log_std: float = -2.9
    """Initial log standard deviation of the Gaussian policy (AMP: -2.9, a fixed std of 0.055)."""
    learn_std: bool = False
    """Whether the log-std is trained."""

    def __post_init__(self) -> None:
        require(self.learning_rate > 0, "ppo.learning_rate", "must be positive, e.g. 3e-4")
        require(0 < self.gamma <= 1, "ppo.gamma", "must lie in (0, 1]")
        require(0 <= self.lam <= 1, "ppo.lam", "must lie in [0, 1]")
        require(self.clip > 0, "ppo.clip", "must be positive, e.g. 0.2")
        require(self.value_clip is None or self.value_clip > 0, "ppo.value_clip", "must be positive or None")
        require(self.epochs >= 1 and self.minibatches >= 1, "ppo.epochs/minibatches", "must be at least 1")
        require(self.max_grad_norm > 0, "ppo.max_grad_norm", "must be positive")
        require(self.target_kl is None or self.target_kl > 0, "ppo.target_kl", "must be positive or None")
        for name in ("actor_hidden", "critic_hidden"):  # a width of 0 gives a network that ignores its input
            widths = getattr(self, name)
            require(len(widths) > 0 and all(int(w) >= 1 for w in widths), f"ppo.{name}",
                    f"must be layer widths >= 1, e.g. 256,128 (got {widths})")  # fmt: skip
