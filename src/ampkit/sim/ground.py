"""Distances from MuJoCo's floor to a character's bodies, and the bodies a clip itself sets on the ground.

A body's distance is that of its nearest collision geom (``mj_geomDistance``, so boxes, spheres,
capsules and meshes alike; negative where a geom penetrates the floor). A reference clip "touches
the ground with" a body when some frame brings the body within a margin of the floor: a cartwheel
touches with the wrists, a roll with the back, a walk with the feet alone. Falls are judged against
that set (:class:`ampkit.envs.character_env.CharacterEnv`): touching the ground with a body the clip
keeps off it is a fall, whatever the clip.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ampkit.errors import ConfigError


def body_floor_distance(model: Any, qpos: np.ndarray, bodies: np.ndarray | list[int]) -> np.ndarray:
    """``[T, B]`` distance (m) from the floor geom ``floor`` to each body's nearest collision geom.

    Args:
        model: an ``MjModel`` with a geom named ``floor`` (:func:`ampkit.characters.mjcf.load_model`).
        qpos: ``[T, nq]`` configurations (forward kinematics only; velocities play no part).
        bodies: ``B`` MuJoCo body ids; a body without a collision geom gets ``inf``.

    Returns:
        float64 ``[T, B]``; distances beyond 10 m read as 10.
    """
    import mujoco

    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    if floor < 0:
        raise ConfigError("floor distances need the character model with its floor (ampkit.characters.mjcf.load_model)")
    qpos = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    if qpos.shape[1] != model.nq:
        raise ConfigError(f"qpos has {qpos.shape[1]} numbers a frame; the model has nq = {model.nq}")
    body_of = np.asarray(model.geom_bodyid)
    collide = (np.asarray(model.geom_contype) != 0) | (np.asarray(model.geom_conaffinity) != 0)
    geoms = [np.flatnonzero((body_of == b) & collide) for b in bodies]
    d = mujoco.MjData(model)
    out = np.full((len(qpos), len(geoms)), np.inf)
    for t, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        for j, gs in enumerate(geoms):
            if len(gs):
                out[t, j] = min(mujoco.mj_geomDistance(model, d, floor, int(g), 10.0, None) for g in gs)
    return out


def ground_bodies(distance: np.ndarray, margin: float) -> np.ndarray:
    """``[B]`` bool: the bodies that some frame of ``distance [T, B]`` brings within ``margin`` (m) of the floor."""
    return np.asarray(distance).min(axis=0) < margin


def clip_ground_bodies(sim: Any, clips: list[Any], margin: float) -> torch.Tensor:
    """``[C, B]`` bool, skeleton body order: the bodies each clip may touch the ground with.

    Those are the character's feet and every body that one of the clip's frames brings within ``margin``
    (m) of the floor (:func:`body_floor_distance`); ``sim`` is a :class:`~ampkit.sim.BatchSim` or a WarpSim.
    """
    feet = np.zeros(sim.skeleton.num_bodies, dtype=bool)
    feet[[sim.skeleton.body_index(n) for n in sim.spec.foot_bodies]] = True
    rows = []  # clips: MotionClip-like (root_pos, root_rot, dof_pos)
    for clip in clips:
        qpos = sim.map.qpos(clip.root_pos, clip.root_rot, clip.dof_pos)
        rows.append(ground_bodies(body_floor_distance(sim.model, qpos, sim.map.body_ids), margin) | feet)
    return torch.as_tensor(np.stack(rows))
