"""Discriminator-free evaluation: style-fidelity and pose metrics as pure functions."""

from ampkit.eval.metrics import frechet_distance, gaussian_fit, style_distance

__all__ = ["frechet_distance", "gaussian_fit", "style_distance"]
