"""Safety reward kernels against hand-computed values."""

import pytest
import torch

from ampkit.envs.safety import (
    SafetyRewardConfig,
    action_rate_penalty,
    foot_clearance_penalty,
    foot_impact_penalty,
    safety_reward,
    stumble_penalty,
    torque_penalty,
)
from ampkit.errors import ConfigError


def test_torque_and_action_rate():
    tau = torch.tensor([[1.0, -2.0, 3.0], [0.0, 0.0, 0.0]])
    assert torch.equal(torque_penalty(tau), torch.tensor([14.0, 0.0]))
    a, b = torch.tensor([[0.5, 0.5]]), torch.tensor([[0.0, 1.5]])
    assert torch.allclose(action_rate_penalty(a, b), torch.tensor([0.25 + 1.0]))


def test_foot_impact_counts_only_rising_force():
    now = torch.tensor([[100.0, 20.0, 0.0]])
    before = torch.tensor([[40.0, 50.0, 0.0]])
    assert torch.allclose(foot_impact_penalty(now, before), torch.tensor([60.0]))


def test_stumble_counts_feet_pushed_sideways():
    f = torch.tensor([[[30.0, 40.0, 20.0], [10.0, 0.0, 100.0], [0.0, 0.0, 0.0]]])  # |h|=50 > 2*20; 10 < 200; 0 > 0 no
    assert torch.equal(stumble_penalty(f, ratio=2.0), torch.tensor([1.0]))


def test_foot_clearance():
    h = torch.tensor([[0.02, 0.10, 0.0]])
    v = torch.tensor([[2.0, 2.0, 0.0]])  # third foot in stance: free
    assert torch.allclose(foot_clearance_penalty(h, v, 0.08), torch.tensor([(0.06**2) * 2.0]))


def test_safety_reward_weights_and_skips():
    terms = {"torque": torch.tensor([10.0, 0.0]), "action_rate": torch.tensor([1.0, 2.0])}
    cfg = SafetyRewardConfig(torque=0.1, action_rate=0.5)
    r, parts = safety_reward(terms, cfg)
    assert torch.allclose(r, torch.tensor([-(1.0 + 0.5), -(0.0 + 1.0)]))
    assert set(parts) == {"torque", "action_rate"}
    r0, parts0 = safety_reward(terms, SafetyRewardConfig())
    assert torch.equal(r0, torch.zeros(2)) and parts0 == {}


def test_safety_config_errors():
    with pytest.raises(ConfigError, match="torque = -1"):
        SafetyRewardConfig(torque=-1.0)
    with pytest.raises(ConfigError, match="no 'stumble' term"):
        safety_reward({"torque": torch.zeros(2)}, SafetyRewardConfig(stumble=1.0))
