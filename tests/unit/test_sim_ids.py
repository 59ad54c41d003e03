"""The environment-id and foot-mask helpers that BatchSim and WarpSim share, against hand-written answers."""

import numpy as np
import pytest
import torch

from ampkit.characters import get_character
from ampkit.errors import ConfigError
from ampkit.sim.batch_sim import env_ids, non_foot_mask


def test_env_ids_accepts_none_indices_tensors_and_masks():
    assert env_ids(None, 4).tolist() == [0, 1, 2, 3]
    assert env_ids([3, 0], 4).tolist() == [3, 0]  # order kept
    assert env_ids(torch.tensor([[2], [1]]), 4).tolist() == [2, 1]  # flattened
    assert env_ids(np.array([False, True, False, True]), 4).tolist() == [1, 3]
    assert env_ids(torch.tensor([True, False, False, False]), 4).tolist() == [0]
    assert env_ids([], 4).tolist() == []
    assert env_ids([1], 4).dtype == np.int64


@pytest.mark.parametrize(
    "ids, msg",
    [([0, 4], r"must lie in \[0, 4\), got 0\.\.4"), ([-1], r"got -1\.\.-1"), ([2, 1, 2], r"distinct, got \[2, 1, 2\]")],
)
def test_env_ids_rejects_out_of_range_and_repeated_ids(ids, msg):
    with pytest.raises(ConfigError, match=msg):
        env_ids(ids, 4)


def test_non_foot_mask_leaves_out_exactly_the_feet():
    # humanoid: 15 bodies, feet right_ankle (5) and left_ankle (11), read off the URDF's body order
    mask = non_foot_mask(get_character("humanoid"))
    assert mask.dtype == torch.bool and mask.shape == (15,)
    assert torch.nonzero(~mask).squeeze(-1).tolist() == [5, 11]
    # laikago (pybullet's laikago_toes.urdf): 17 bodies; the 4 toes and 4 lower legs may touch the floor
    spec = get_character("laikago")
    mask, names = non_foot_mask(spec), spec.skeleton().body_names
    assert mask.shape == (17,)
    feet = {names[i] for i in torch.nonzero(~mask).squeeze(-1).tolist()}
    legs = ("FR", "FL", "RR", "RL")
    assert feet == {f"toe{leg}" for leg in legs} | {f"{leg}_lower_leg" for leg in legs}
