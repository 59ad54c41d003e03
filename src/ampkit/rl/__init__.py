"""Reinforcement learning: GAE, PPO, rollout storage and a Gaussian actor-critic."""
