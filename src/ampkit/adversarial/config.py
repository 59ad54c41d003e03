"""The adversarial motion prior's config: discriminators, their regularisers, the style reward and the mix."""

from __future__ import annotations

from dataclasses import dataclass

from ampkit.adversarial.losses import DISC_LOSSES
from ampkit.adversarial.rewards import STYLE_REWARD_KINDS
from ampkit.errors import require


@dataclass(frozen=True)
class AMPConfig:
    """The discriminator, its regularisers, the style reward and the reward mix."""

    enabled: bool = True
    """Train a discriminator and add its style reward; False gives task-only PPO."""
    hidden: tuple[int, ...] = (1024, 512)
    """Discriminator MLP widths (ReLU)."""
    loss: str = "bce"
    """Discriminator loss: bce, lsgan (targets +1/-1, paper), lsgan_vibe (1/0) or wasserstein."""
    reward_kind: str = "gail"
    """Style reward: gail (-log(max(1-sigmoid(d), 1e-4))), lsgan (max(0, 1-0.25(d-1)^2)) or log_d."""
    reward_scale: float = 2.0
    """Multiplier of the style reward."""
    w_task: float = 0.5
    """Weight of the task reward in ``w_task * r_task + w_style * r_style``."""
    w_style: float = 0.5
    """Weight of the style reward."""
    grad_penalty: float = 5.0
    """Weight of the gradient penalty ``grad_penalty * mean ||grad_z D||^2`` on real samples w.r.t. normalised
    features. The paper writes ``(w_gp / 2) E ||grad D||^2`` with ``w_gp = 10``: that is 5 here."""
    logit_reg: float = 0.05
    """Weight of the squared logit-layer weights."""
    weight_decay: float = 1e-4
    """Weight of the squared weights of every discriminator layer."""
    learning_rate: float = 1e-4
    """Adam step size of the discriminator (its own optimiser, never shared with the policy)."""
    updates_per_ppo_step: float = 1.0
    """Discriminator gradient steps per PPO minibatch step (1.0 = one to one)."""
    batch_size: int = 0
    """Samples per discriminator batch, real and fake each; 0 uses the PPO minibatch size."""
    replay_capacity: int = 100_000
    """Entries in the replay buffer of policy features."""
    replay_fraction: float = 0.5
    """Fraction of each fake batch drawn from the replay buffer (the rest from the fresh rollout)."""
    reference_bank: int = 0
    """Reference windows per style held in a bank (:mod:`ampkit.adversarial.reference_bank`) from which
    every discriminator batch is drawn, one slice rewritten per iteration; 0: fresh windows for every batch."""
    reference_bank_slices: int = 8
    """Slices of the bank; one is rewritten per iteration, so a window is used for this many iterations."""
    mask_constant_features: bool = True
    """Leave out of the discriminator every feature that the reference clips never vary (std < 1e-4 over
    4096 windows; e.g. the neck in walk and run): simulated jitter there tells policy from reference
    perfectly and carries no style."""

    def __post_init__(self) -> None:
        require(self.loss in DISC_LOSSES, "amp.loss", f"use one of {DISC_LOSSES}")
        require(self.reward_kind in STYLE_REWARD_KINDS, "amp.reward_kind", f"use one of {STYLE_REWARD_KINDS}")
        require(len(self.hidden) >= 1 and min(self.hidden) > 0, "amp.hidden", "give at least one positive width")
        require(self.reward_scale > 0, "amp.reward_scale", "must be positive")
        require(self.w_task >= 0 and self.w_style >= 0, "amp.w_task/w_style", "must be non-negative")
        for name in ("grad_penalty", "logit_reg", "weight_decay"):
            require(getattr(self, name) >= 0, f"amp.{name}", "must be non-negative")
        require(self.learning_rate > 0, "amp.learning_rate", "must be positive")
        require(self.updates_per_ppo_step > 0, "amp.updates_per_ppo_step", "must be positive")
        require(self.batch_size >= 0, "amp.batch_size", "must be >= 0 (0: the PPO minibatch size)")
        require(self.replay_capacity > 0, "amp.replay_capacity", "must be positive, e.g. 100000")
        require(0 <= self.replay_fraction <= 1, "amp.replay_fraction", "must lie in [0, 1]")
        require(self.reference_bank_slices >= 1, "amp.reference_bank_slices", "must be at least 1")
        require(
            self.reference_bank == 0 or self.reference_bank % self.reference_bank_slices == 0,
            "amp.reference_bank",
            f"must be 0 (off) or a positive multiple of amp.reference_bank_slices = {self.reference_bank_slices}",
        )
