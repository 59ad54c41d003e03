import pytest
import torch

from ampkit.adversarial.replay import FeatureReplayBuffer


def test_fifo_keeps_the_newest():
    buf = FeatureReplayBuffer(capacity=5, dim=1)
    buf.add(torch.arange(3.0)[:, None])
    assert len(buf) == 3
    buf.add(torch.arange(3.0, 7.0)[:, None])
    assert len(buf) == 5
    assert sorted(buf.data[:, 0].tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]
    buf.add(torch.arange(10.0, 20.0)[:, None])  # larger than capacity: only the last 5
    assert sorted(buf.data[:, 0].tolist()) == [15.0, 16.0, 17.0, 18.0, 19.0]


def test_sample_only_stored_entries_and_seeded():
    buf = FeatureReplayBuffer(capacity=100, dim=2)
    buf.add(torch.ones(4, 2))
    s = buf.sample(50, generator=torch.Generator().manual_seed(0))
    assert s.shape == (50, 2) and torch.equal(s, torch.ones(50, 2))  # never the unfilled zero slots
    buf.add(torch.arange(20.0).reshape(10, 2))
    a = buf.sample(8, generator=torch.Generator().manual_seed(3))
    b = buf.sample(8, generator=torch.Generator().manual_seed(3))
    assert torch.equal(a, b)


def test_empty_and_bad_capacity():
    with pytest.raises(ValueError):
        FeatureReplayBuffer(0, 2)
    with pytest.raises(ValueError, match="empty"):
        FeatureReplayBuffer(3, 2).sample(1)
