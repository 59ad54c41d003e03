"""Adversarial motion priors as a loss for pose-sequence models (structured prediction).

- :mod:`ampkit.structured.priors`: GRU sequence discriminators, a holistic one and J per-joint
  ones run as one batched computation.
- :mod:`ampkit.structured.loss`: :class:`AMPLoss`, the discriminator/generator losses with
  per-joint weights, gradient penalty and the feature regulariser.
- :mod:`ampkit.structured.data` and :mod:`ampkit.structured.lifting`: the 2D-to-3D pose-lifting
  experiment built from the shipped mocap (``ampkit pose-demo``).
"""

from ampkit.structured.loss import AMPLoss, AMPLossConfig
from ampkit.structured.priors import HolisticGRUPrior, LoopedPerJointPrior, PerJointGRUPrior, sequence_features

__all__ = [
    "AMPLoss",
    "AMPLossConfig",
    "HolisticGRUPrior",
    "LoopedPerJointPrior",
    "PerJointGRUPrior",
    "sequence_features",
]
