"""Discriminator-free evaluation: motion and pose metrics, renders and plots."""
