"""Write domain-randomisation draws into a BatchSim's per-environment MuJoCo models.

``mujoco.batch.Batch.expand`` gives each simulation its own copy of a model field; this module
writes the draws of :func:`ampkit.envs.randomization.sample_parameters` into those copies, for
any subset of environments (typically the ones being reset), with no loop over environments:

- friction: the sliding coefficient of every geom (MuJoCo takes the larger of a contact
  pair's two, so the ground contact follows the draw);
- mass: each body's mass *and* inertia scaled by its factor (the same density change), then
  ``set_const`` so the derived constants follow;
- PD gains: stiffness (``gainprm[0]``, ``-biasprm[1]``) and damping (``-biasprm[2]``) of every
  position/orientation servo scaled by the env's factor.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch

from ampkit.sim.batch_sim import BatchSim, Ids, env_ids


class ModelDraws(Protocol):
    """Per-environment model parameters to write (``ampkit.envs.randomization.RandomizedParameters`` is one)."""

    friction: torch.Tensor | None
    mass_scale: torch.Tensor | None
    pd_gain_scale: torch.Tensor | None


def apply_randomization(sim: BatchSim, params: ModelDraws, ids: Ids = None) -> None:
    """Set the randomised model parameters of environments ``ids`` (default: all).

    Args:
        sim: the simulator; its base model holds the nominal values.
        params: one draw per environment (``[N]`` or ``[N, nbody]`` tensors; ``None`` skips).
        ids: environments to update, as every BatchSim method takes them (None: all; indices in any order; a
            bool mask); MuJoCo's ``set_const`` needs them sorted, so they are sorted first.
    """
    idx = np.sort(env_ids(ids, sim.num_envs))
    if idx.size == 0:
        return
    base = sim.model
    if params.friction is not None:
        fr = sim.batch.expand("geom_friction")
        fr[idx, :, 0] = params.friction.numpy()[idx, None]
    if params.mass_scale is not None:
        bodies = np.asarray(sim.map.body_ids)  # skeleton body order -> MuJoCo body ids
        scale = params.mass_scale.numpy()[idx].astype(np.float64)  # [n, nbody]
        mass = sim.batch.expand("body_mass")
        inertia = sim.batch.expand("body_inertia")
        mass[idx[:, None], bodies[None, :]] = base.body_mass[bodies] * scale
        inertia[idx[:, None], bodies[None, :]] = base.body_inertia[bodies] * scale[..., None]
        sim.batch.set_const(idx)
    if params.pd_gain_scale is not None:
        k = params.pd_gain_scale.numpy()[idx].astype(np.float64)[:, None]  # [n, 1]
        gain = sim.batch.expand("actuator_gainprm")
        bias = sim.batch.expand("actuator_biasprm")
        gain[idx, :, 0] = base.actuator_gainprm[:, 0] * k
        bias[idx, :, 1] = base.actuator_biasprm[:, 1] * k
        bias[idx, :, 2] = base.actuator_biasprm[:, 2] * k
