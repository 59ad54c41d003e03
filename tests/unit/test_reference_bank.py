"""The reference bank: slices rewritten in turn, rebuilt bit for bit from its write numbers."""

import pytest
import torch

from ampkit.adversarial.reference_bank import ReferenceBank
from ampkit.errors import ConfigError

CALLS: list[int] = []


def sampler(n: int, gen: torch.Generator) -> dict[int, torch.Tensor]:
    """Two styles; each window's first entry is a random draw, so slices written by different writes differ."""
    CALLS.append(n)
    x = torch.rand(n, 3, generator=gen)
    return {0: x, 2: -x}


def test_slices_are_rewritten_oldest_first_and_live_slices_refreshes():
    CALLS.clear()
    bank = ReferenceBank(sampler, size=12, slices=4, seed=5)
    assert CALLS == [3, 3, 3, 3] and bank.writes == [0, 1, 2, 3] and bank.count == 4
    assert set(bank.data) == {0, 2} and torch.equal(bank.data[2], -bank.data[0])
    before = bank.data[0].clone()
    bank.refresh()  # write 4 goes to slice 0
    assert bank.writes == [4, 1, 2, 3] and CALLS[-1] == 3
    assert not torch.equal(bank.data[0][:3], before[:3]) and torch.equal(bank.data[0][3:], before[3:])
    for _ in range(3):
        bank.refresh()
    assert bank.writes == [4, 5, 6, 7]  # after `slices` refreshes every window is new
    assert not (bank.data[0] == before).all(dim=1).any()


def test_a_bank_rebuilt_from_its_state_equals_the_original_bit_for_bit():
    bank = ReferenceBank(sampler, size=12, slices=4, seed=5)
    for _ in range(6):
        bank.refresh()
    fresh = ReferenceBank(sampler, size=12, slices=4, seed=5)
    assert not torch.equal(fresh.data[0], bank.data[0])
    fresh.load_state_dict(bank.state_dict())
    assert torch.equal(fresh.data[0], bank.data[0]) and torch.equal(fresh.data[2], bank.data[2])
    assert fresh.writes == bank.writes and fresh.count == bank.count == 10
    bank.refresh()
    fresh.refresh()
    assert torch.equal(fresh.data[0], bank.data[0])
    other_seed = ReferenceBank(sampler, size=12, slices=4, seed=6)
    assert not torch.equal(other_seed.data[0], bank.data[0])


def test_samples_draw_the_same_rows_of_every_style_uniformly():
    bank = ReferenceBank(sampler, size=400, slices=4, seed=0)
    out = bank.sample(20_000, torch.Generator().manual_seed(1))
    assert torch.equal(out[2], -out[0])
    rows = (out[0][:, None, :] == bank.data[0][None]).all(-1).float().argmax(-1)
    counts = torch.bincount(rows, minlength=400).double()
    assert counts.min() > 0 and abs(counts.mean() - 50.0) < 1e-9 and counts.std() < 12  # Poisson(50): std ~7


@pytest.mark.parametrize("size,slices", [(10, 4), (0, 1), (3, 4)])
def test_a_size_that_is_not_a_multiple_of_the_slices_is_refused(size, slices):
    with pytest.raises(ConfigError, match="multiple"):
        ReferenceBank(sampler, size, slices, 0)


def test_humanoid_bank_windows_match_fresh_windows_to_the_noise_floor():
    """Windows drawn from the bank have the reference's distribution: their style distance to fresh
    windows is that of two fresh samples (a bank that froze one phase of the clip would be far off)."""
    from ampkit.envs import make_env
    from ampkit.eval.metrics import style_distance

    env = make_env("humanoid-imitate", 1, 0, threads=1)
    bank = ReferenceBank(lambda n, g: {0: env.sample_reference_amp_obs(n, g)}, 8192, 8, seed=3)
    g = torch.Generator().manual_seed(4)
    fresh_a, fresh_b = env.sample_reference_amp_obs(4096, g), env.sample_reference_amp_obs(4096, g)
    floor = style_distance(fresh_a, fresh_b)
    d = style_distance(bank.sample(4096, g)[0], fresh_a)
    assert d < 3 * floor + 0.05, (d, floor)
    # a bank of one slice of 8 windows is far from the reference
    tiny = ReferenceBank(lambda n, g: {0: env.sample_reference_amp_obs(n, g)}, 8, 1, seed=3)
    assert style_distance(tiny.sample(4096, g)[0], fresh_a) > 10 * max(d, floor)
