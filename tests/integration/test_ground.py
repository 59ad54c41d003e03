"""Floor distances and the per-clip ground bodies: a fall is a contact the clip itself does not make."""

import mujoco
import numpy as np
import pytest
import torch

from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
from ampkit.errors import ConfigError
from ampkit.sim.ground import body_floor_distance, ground_bodies


def _support_height(m, d, g: int) -> float:
    """The lowest point of a sphere, capsule or box geom above z = 0, from its pose and size alone."""
    z, rot, size = d.geom_xpos[g, 2], d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
    kind = m.geom_type[g]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return z - size[0]
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:  # radius size[0], half length size[1] along local z
        return z - abs(rot[2, 2]) * size[1] - size[0]
    assert kind == mujoco.mjtGeom.mjGEOM_BOX
    return z - float(np.abs(rot[2]) @ size[:3])


def test_floor_distance_is_the_lowest_point_of_each_body() -> None:
    env = CharacterEnv(1, cfg=CharacterEnvConfig(clips=("humanoid3d_cartwheel",), threads=1))
    clip, m = env.lib.clips[0], env.sim.model
    qpos = env.sim.map.qpos(clip.root_pos[[0, 40, 87]], clip.root_rot[[0, 40, 87]], clip.dof_pos[[0, 40, 87]])
    qpos[:, 2] += 0.3  # every body clear of the floor: distances, not penetration depths
    bodies = env.sim.map.body_ids
    dist = body_floor_distance(m, qpos, bodies)
    assert dist.shape == (3, len(bodies))
    d = mujoco.MjData(m)
    for t, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        for j, b in enumerate(bodies):
            geoms = np.flatnonzero(m.geom_bodyid == b)
            assert dist[t, j] == pytest.approx(min(_support_height(m, d, int(g)) for g in geoms), abs=1e-6)


def test_ground_bodies_and_errors() -> None:
    dist = np.array([[0.5, 0.02, 0.0], [0.04, 0.3, -0.01]])
    assert ground_bodies(dist, 0.03).tolist() == [False, True, True]
    assert ground_bodies(dist, 0.05).tolist() == [True, True, True]
    env = CharacterEnv(1, cfg=CharacterEnvConfig(threads=1))
    with pytest.raises(ConfigError, match="nq"):
        body_floor_distance(env.sim.model, np.zeros((2, 5)), [1])
    with pytest.raises(ConfigError, match="ground_margin"):
        CharacterEnvConfig(ground_margin=-0.1)


def test_each_clip_touches_the_ground_with_its_own_bodies() -> None:
    clips = ("humanoid3d_walk", "humanoid3d_cartwheel", "humanoid3d_roll")
    env = CharacterEnv(3, cfg=CharacterEnvConfig(clips=clips, threads=1))
    names = env.sim.skeleton.body_names
    rows = zip(clips, env.ground_ok, strict=True)
    ok = {c: {n for n, k in zip(names, row.tolist(), strict=True) if k} for c, row in rows}
    assert ok["humanoid3d_walk"] == {"left_ankle", "right_ankle"}  # the knees stay 5.7 cm above the floor
    assert ok["humanoid3d_cartwheel"] == {"left_ankle", "right_ankle", "left_wrist", "right_wrist"}
    assert {"root", "chest", "neck"} <= ok["humanoid3d_roll"]


def test_a_planted_hand_is_a_fall_in_a_walk_and_not_in_a_cartwheel() -> None:
    """The same state (cartwheel frame 87, right wrist on the floor) in two envs, judged by two clips."""
    env = CharacterEnv(2, cfg=CharacterEnvConfig(clips=("humanoid3d_walk", "humanoid3d_cartwheel"), threads=1))
    clip = env.lib.clips[1]
    frame = 87
    t = torch.full((2,), frame * float(np.asarray(clip.frame_dt).reshape(-1)[0]), dtype=torch.float64)
    env.reset_at(torch.tensor([1, 1]), t)
    env.clip_ids[:] = torch.tensor([0, 1])  # env 0 is judged by the walk, env 1 by the cartwheel
    nxt = env.lib.sample(torch.tensor([1, 1]), t + env.dt).dof_pos.float()
    _, _, dones, extras = env.step(nxt - env.action_offset)
    wrist = env.sim.skeleton.body_index("right_wrist")
    assert bool(env.sim.body_contact()[1, wrist])  # env 1 (not reset) still has the hand down
    assert extras["fallen"].tolist() == [True, False]
    assert dones.tolist() == [True, False]
