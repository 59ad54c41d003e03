"""Batched MuJoCo simulation: N characters stepped together in C, states as :class:`~ampkit.state.BodyState`."""

from __future__ import annotations

from ampkit.sim.batch_sim import BatchSim, SimStep
from ampkit.sim.state_map import StateMap

__all__ = ["BatchSim", "SimStep", "StateMap"]
