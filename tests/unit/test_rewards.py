import math

import pytest
import torch

from ampkit.adversarial import style_reward
from ampkit.adversarial.rewards import combine_rewards
from ampkit.errors import ConfigError


def test_lsgan_reward_known_logits():
    d = torch.tensor([1.0, 0.0, -1.0, -3.0, 3.0, 2.0])
    want = torch.tensor([1.0, 0.75, 0.0, 0.0, 0.0, 0.75])
    assert torch.allclose(style_reward(d, "lsgan", 1.0), want)
    assert torch.allclose(style_reward(d, "lsgan", 2.0), 2 * want)


def test_gail_reward_known_logits():
    d = torch.tensor([0.0, 2.0, 50.0])
    want = torch.tensor([math.log(2.0), -math.log(1 - 1 / (1 + math.exp(-2.0))), -math.log(1e-4)])
    assert torch.allclose(style_reward(d, "gail", 1.0), want, atol=1e-5)
    assert torch.allclose(style_reward(d, "gail", 0.5), 0.5 * want, atol=1e-5)


def test_log_d_reward_known_logits():
    d = torch.tensor([0.0, -1.0, -50.0])
    want = torch.tensor([-math.log(2.0), math.log(1 / (1 + math.exp(1.0))), math.log(1e-4)])
    assert torch.allclose(style_reward(d, "log_d", 1.0), want, atol=1e-5)


def test_reward_keeps_shape_and_rejects_unknown_kind():
    assert style_reward(torch.zeros(4, 1), "lsgan", 2.0).shape == (4, 1)
    with pytest.raises(ConfigError, match="kind"):
        style_reward(torch.zeros(2), "wgan", 1.0)


def test_combine():
    out = combine_rewards(torch.tensor([1.0, 2.0]), torch.tensor([4.0, 0.0]), 0.5, 0.25)
    assert torch.allclose(out, torch.tensor([1.5, 1.0]))
