"""ampkit: Adversarial Motion Priors that train on a laptop CPU."""

__version__ = "0.1.0"
