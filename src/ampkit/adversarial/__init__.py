"""The adversarial motion prior: discriminator networks, losses, penalties, style rewards, replay, normaliser."""

from ampkit.adversarial.rewards import style_reward

__all__ = ["style_reward"]
