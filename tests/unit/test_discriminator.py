import pytest
import torch

from ampkit.adversarial.networks import Discriminator
from ampkit.adversarial.objective import discriminator_objective
from ampkit.adversarial.penalties import gradient_penalty
from ampkit.errors import ConfigError


def _disc(seed=0, dim=3, hidden=(16, 16)):
    torch.manual_seed(seed)
    return Discriminator(dim, hidden)


def test_gradient_penalty_is_taken_on_normalised_real_inputs():
    d = _disc()
    g = torch.Generator().manual_seed(0)
    scale = torch.tensor([10.0, 0.1, 1.0])
    d.normalizer.update(torch.randn(4096, 3, generator=g) * scale)
    real, fake = torch.randn(64, 3, generator=g) * scale, torch.randn(64, 3, generator=g) * scale
    _, stats = discriminator_objective(d, real, fake, "bce", grad_penalty=5.0, logit_reg=0.0, weight_decay=0.0)
    z = d.normalize(real).detach().requires_grad_(True)
    want = gradient_penalty(d.logits_from_normalized(z), z).item()
    raw = real.clone().requires_grad_(True)
    raw_gp = gradient_penalty(d(raw), raw).item()
    assert stats["disc/grad_penalty"] == pytest.approx(want, rel=1e-5)
    assert abs(raw_gp - want) / want > 0.5  # the raw-input penalty is a different number


def test_objective_total_is_weighted_sum_of_parts():
    d = _disc()
    real, fake = torch.randn(32, 3), torch.randn(32, 3) + 1
    total, stats = discriminator_objective(d, real, fake, "bce", grad_penalty=5.0, logit_reg=0.05, weight_decay=1e-4)
    logit_sq = d.logit.weight.square().sum().item()
    wd = sum(w.square().sum().item() for w in d.weights())
    want = stats["disc/loss"] + 5.0 * stats["disc/grad_penalty"] + 0.05 * logit_sq + 1e-4 * wd
    assert total.item() == pytest.approx(want, rel=1e-5)


def _constant_disc(c):
    d = _disc(hidden=(4,))
    with torch.no_grad():
        for p in d.parameters():
            p.zero_()
        d.logit.bias.fill_(c)
    return d


def test_lsgan_targets_are_applied_in_the_objective():
    x = torch.randn(8, 3)
    for c in (0.0, 0.5, -1.0):
        d = _constant_disc(c)
        _, paper = discriminator_objective(d, x, x, "lsgan", 0.0, 0.0, 0.0)
        _, vibe = discriminator_objective(d, x, x, "lsgan_vibe", 0.0, 0.0, 0.0)
        assert paper["disc/loss"] == pytest.approx((c - 1) ** 2 + (c + 1) ** 2)
        assert vibe["disc/loss"] == pytest.approx((c - 1) ** 2 + c**2)


def test_lsgan_training_drives_logits_to_plus_and_minus_one():
    d = _disc(hidden=(32, 32))
    opt = torch.optim.Adam(d.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(1)
    for _ in range(400):
        real = torch.randn(128, 3, generator=g) + torch.tensor([3.0, 0.0, 0.0])
        fake = torch.randn(128, 3, generator=g) - torch.tensor([3.0, 0.0, 0.0])
        loss, stats = discriminator_objective(d, real, fake, "lsgan", 0.0, 0.0, 0.0)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert stats["disc/real_logit"] == pytest.approx(1.0, abs=0.1)
    assert stats["disc/fake_logit"] == pytest.approx(-1.0, abs=0.1)
    assert stats["disc/acc_real"] > 0.95 and stats["disc/acc_fake"] > 0.95


def test_wasserstein_uses_interpolate_penalty_and_unknown_loss_fails():
    d = _disc()
    real, fake = torch.randn(16, 3), torch.randn(16, 3)
    total, stats = discriminator_objective(d, real, fake, "wasserstein", 10.0, 0.0, 0.0,
                                           generator=torch.Generator().manual_seed(0))
    assert torch.isfinite(total) and stats["disc/grad_penalty"] >= 0
    with pytest.raises(ConfigError, match="loss"):
        discriminator_objective(d, real, fake, "hinge")


def test_discriminator_shapes_and_normaliser_in_state_dict():
    d = _disc(dim=5, hidden=(8, 4))
    assert d(torch.randn(7, 5)).shape == (7,)
    assert d.logit_weight().shape == (1, 4)
    assert len(d.weights()) == 3
    assert {"normalizer.mean", "normalizer.var", "normalizer.count"} <= set(d.state_dict())


def test_constant_reference_features_are_masked_out():
    """A feature the reference never varies is zeroed: D ignores it and the penalty sees no gradient there."""
    d = _disc()
    g = torch.Generator().manual_seed(0)
    ref = torch.randn(512, 3, generator=g)
    ref[:, 1] = 0.25  # constant in every reference window
    assert d.mask_constant_features(ref) == 1
    assert d.feature_mask.tolist() == [1.0, 0.0, 1.0]
    d.normalizer.update(torch.cat((ref, torch.randn(512, 3, generator=g))))
    x = torch.randn(8, 3, generator=g)
    y = x.clone()
    y[:, 1] += 5.0  # the policy "jitters" in the constant feature
    assert torch.equal(d(x), d(y))
    z = d.normalize(x).requires_grad_(True)
    (grad,) = torch.autograd.grad(d.logits_from_normalized(z).sum(), z)
    assert grad[:, 1].abs().max() > 0  # the network itself could use it ...
    x.requires_grad_(True)
    (raw_grad,) = torch.autograd.grad(d(x).sum(), x)
    assert torch.equal(raw_grad[:, 1], torch.zeros(8))  # ... but the masked input carries none
    assert raw_grad[:, [0, 2]].abs().min() > 0
    # The mask is a buffer: saved and restored with the discriminator.
    e = _disc(seed=1)
    e.load_state_dict(d.state_dict())
    assert e.feature_mask.tolist() == [1.0, 0.0, 1.0]
