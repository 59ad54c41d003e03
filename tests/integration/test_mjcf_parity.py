"""MuJoCo bodies sit exactly at the motion layer's link frames: ``data.xpos`` == skeleton FK on every frame."""

import mujoco
import numpy as np
import pytest
import torch

from ampkit import rotations as R
from ampkit.characters.mjcf import load_model
from ampkit.motion.clip import load_clip
from ampkit.sim.state_map import StateMap

CLIPS = ["humanoid3d_walk", "humanoid3d_backflip", "humanoid3d_cartwheel", "humanoid3d_spinkick", "laikago_walk"]


@pytest.mark.parametrize("name", CLIPS)
def test_xpos_equals_fk_on_every_frame(name: str) -> None:
    clip = load_clip(name)
    skel = clip.character.skeleton()
    model = load_model(clip.character)
    data = mujoco.MjData(model)
    smap = StateMap(skel, model)
    qpos = smap.qpos(clip.root_pos, clip.root_rot, clip.dof_pos)
    fk_pos, fk_rot = skel.forward_kinematics(
        torch.as_tensor(clip.root_pos), torch.as_tensor(clip.root_rot), torch.as_tensor(clip.dof_pos)
    )
    pos_err = np.zeros(clip.num_frames)
    rot_err = np.zeros(clip.num_frames)
    for t in range(clip.num_frames):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        pos_err[t] = np.abs(data.xpos[smap.body_ids] - fk_pos[t].numpy()).max()
        dots = np.abs((data.xquat[smap.body_ids] * R.quat_normalize(fk_rot[t].numpy())).sum(-1))
        rot_err[t] = (1.0 - dots).max()
    assert pos_err.max() < 1e-3, f"{name}: worst body is {pos_err.max() * 1000:.3f} mm off"
    assert rot_err.max() < 1e-9
    # The clip moves: a model that ignored qpos would not pass the bound above.
    assert np.ptp(fk_pos.numpy()[:, -1], axis=0).max() > 0.1


def test_body_lists_match_one_to_one() -> None:
    for name in ("humanoid", "laikago"):
        from ampkit.characters import get_character

        spec = get_character(name)
        model = load_model(spec)
        names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, model.nbody)}
        assert names == set(spec.skeleton().body_names)
        assert model.nbody - 1 == spec.skeleton().num_bodies
