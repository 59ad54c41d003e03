import math

import pytest
import torch

from ampkit.adversarial.networks import Discriminator
from ampkit.adversarial.objective import discriminator_objective
from ampkit.adversarial.penalties import gradient_penalty
from ampkit.errors import ConfigError


def _disc(seed=0, dim=3, hidden=(16, 16)):
    torch.manual_seed(seed)
    return Discriminator(dim, hidden)


# A normaliser with known statistics: mean (2, 0, 0), std (10, 0.1, 1) (var + eps = std^2).
MEAN, STD = torch.tensor([2.0, 0.0, 0.0], dtype=torch.float64), torch.tensor([10.0, 0.1, 1.0], dtype=torch.float64)


def _set_normaliser(d):
    with torch.no_grad():
        d.normalizer.mean.copy_(MEAN)
        d.normalizer.var.copy_(STD.square() - d.normalizer.eps)
        d.normalizer.count.fill_(1.0)


def _raw(z):
    """Raw features whose normalised value is ``z``."""
    return (MEAN + STD * torch.tensor(z, dtype=torch.float64)).float()


def _one_unit_disc():
    """``D(z) = 2 relu(z . (1, 2, 2))`` on normalised z: input gradient (2, 4, 4) where the unit is on, else 0."""
    d = _disc(hidden=(1,))
    with torch.no_grad():
        d.trunk[0].weight.copy_(torch.tensor([[1.0, 2.0, 2.0]]))
        d.trunk[0].bias.zero_()
        d.logit.weight.fill_(2.0)
        d.logit.bias.zero_()
    _set_normaliser(d)
    return d


# Normalised real inputs: the unit is on for 3 of 4 (u . z = 1, 2, -2, 5); fake: off for all (u . z < 0).
Z_REAL = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 1.0, 1.0]]
Z_FAKE = [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, -1.0, -1.0]]


def test_gradient_penalty_leaves_out_the_masked_features():
    # D(z) = 2 relu(z . (1, 2, 2)) with feature 1 masked; one real window at z = (1, 0, 0): the unit is on, the
    # logit's slope along the live features 0 and 2 is (2, 4): 4 + 16 = 20 (with the masked one, 36)
    d = _one_unit_disc()
    d.feature_mask.copy_(torch.tensor([1.0, 0.0, 1.0]))
    real, fake = _raw([[1.0, 0.0, 0.0]]), _raw([[-1.0, 0.0, 0.0]])
    for loss in ("bce", "lsgan"):
        _, stats = discriminator_objective(d, real, fake, loss, grad_penalty=5.0, logit_reg=0.0, weight_decay=0.0)
        assert stats["disc/grad_penalty"] == pytest.approx(20.0, rel=1e-6)
    # WGAN-GP on the interpolate of (1, 0, 0) and (-1, 0, 0) at alpha: the unit is on where alpha > 1/2, off else
    g = torch.Generator().manual_seed(3)
    alpha = float(torch.rand(1, generator=torch.Generator().manual_seed(3))[0])
    _, stats = discriminator_objective(d, real, fake, "wasserstein", 5.0, 0.0, 0.0, generator=g)
    norm = math.sqrt(20.0) if alpha > 0.5 else 0.0
    assert stats["disc/grad_penalty"] == pytest.approx((norm - 1.0) ** 2, rel=1e-6)


def test_accuracy_splits_at_the_midpoint_of_the_loss_targets():
    # the one-unit D gives 2 relu(u . z): real (1, 0, 0) -> 2, (0, 0, 0.1) -> 0.4; fake (-1, 0, 0) -> 0 (its target
    # under lsgan_vibe's 1/0; under bce the midpoint, neither). 0.4 is on the fake side under lsgan_vibe only
    d = _one_unit_disc()
    real, fake = _raw([[1.0, 0.0, 0.0], [0.0, 0.0, 0.1]]), _raw([[-1.0, 0.0, 0.0], [0.0, 0.0, 0.1]])
    _, vibe = discriminator_objective(d, real, fake, "lsgan_vibe", 0.0, 0.0, 0.0)
    assert (vibe["disc/acc_real"], vibe["disc/acc_fake"]) == (0.5, 1.0)
    _, bce = discriminator_objective(d, real, fake, "bce", 0.0, 0.0, 0.0)
    assert (bce["disc/acc_real"], bce["disc/acc_fake"]) == (1.0, 0.0)


def test_gradient_penalty_is_taken_on_normalised_real_inputs():
    d = _one_unit_disc()
    real, fake = _raw(Z_REAL), _raw(Z_FAKE)
    _, stats = discriminator_objective(d, real, fake, "bce", grad_penalty=5.0, logit_reg=0.0, weight_decay=0.0)
    # On real z: ||(2, 4, 4)||^2 = 36 for 3 of the 4 samples, 0 for the other: 27. (On the fakes it
    # would be 0; w.r.t. the raw inputs the gradient is (2, 4, 4) / std, 1616.04 * 3 / 4 = 1212.03.)
    assert stats["disc/grad_penalty"] == pytest.approx(27.0, rel=1e-6)
    raw = real.clone().requires_grad_(True)
    assert gradient_penalty(d(raw), raw).item() == pytest.approx(1212.03, rel=1e-5)
    # Logits 2 relu(u . z): real 2, 4, 0, 10 (mean 4), fake all 0.
    assert stats["disc/real_logit"] == pytest.approx(4.0, rel=1e-6) and stats["disc/fake_logit"] == 0.0
    assert stats["disc/acc_real"] == 0.75 and stats["disc/acc_fake"] == 0.0  # a logit of 0 is not "fake" (< 0)
    sp = [math.log1p(math.exp(-x)) for x in (2.0, 4.0, 0.0, 10.0)]  # softplus(-d_real)
    assert stats["disc/loss"] == pytest.approx(sum(sp) / 4 + math.log(2.0), rel=1e-6)


def test_objective_total_is_weighted_sum_of_parts():
    d = _one_unit_disc()
    total, stats = discriminator_objective(d, _raw(Z_REAL), _raw(Z_FAKE), "bce", grad_penalty=5.0, logit_reg=0.05,
                                           weight_decay=1e-4)  # fmt: skip
    # BCE as above; penalty 27; logit layer weights 2^2 = 4; all weights 1 + 4 + 4 + 4 = 13.
    bce = sum(math.log1p(math.exp(-x)) for x in (2.0, 4.0, 0.0, 10.0)) / 4 + math.log(2.0)
    assert total.item() == pytest.approx(bce + 5.0 * 27.0 + 0.05 * 4.0 + 1e-4 * 13.0, rel=1e-6)
    assert stats["disc/loss"] == pytest.approx(bce, rel=1e-6)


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
    # A linear critic D(z) = w . z + 0.7 on normalised z, w = (2, 1, 2): the input gradient is w everywhere,
    # so the WGAN-GP penalty is (||w|| - 1)^2 = (3 - 1)^2 = 4 at any interpolate (zero-centred: 9; w.r.t.
    # the raw inputs w / std = (0.2, 10, 2): (10.2 - 1)^2 = 84.64).
    d = _disc(hidden=())
    with torch.no_grad():
        d.logit.weight.copy_(torch.tensor([[2.0, 1.0, 2.0]]))
        d.logit.bias.fill_(0.7)
    _set_normaliser(d)
    z_real = [[1.0, 0.0, 0.0], [3.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]  # mean (1, 0, 0): D = 2.7
    z_fake = [[0.0, 0.0, -1.0], [2.0, 0.0, -3.0], [-2.0, 0.0, 1.0]]  # mean (0, 0, -1): D = -1.3
    total, stats = discriminator_objective(d, _raw(z_real), _raw(z_fake), "wasserstein", 10.0, 0.0, 0.0,
                                           generator=torch.Generator().manual_seed(0))  # fmt: skip
    assert stats["disc/grad_penalty"] == pytest.approx(4.0, rel=1e-6)
    assert stats["disc/loss"] == pytest.approx(-1.3 - 2.7, rel=1e-6)  # mean D(fake) - mean D(real)
    assert total.item() == pytest.approx(-4.0 + 10.0 * 4.0, rel=1e-6)
    # The penalty is taken between paired real and fake samples: one ReLU unit on z . (1, 0, 0) that is
    # on at every real (z_0 = 1) and off at every fake (z_0 = -1) is on at alpha real + (1 - alpha) fake
    # iff alpha > 1/2, where the gradient is (2, 0, 0): (2 - 1)^2 = 1; where it is off: (0 - 1)^2 = 1 as well,
    # so take a slope of 3 instead: (3 - 1)^2 = 4 on, 1 off.
    d1 = _disc(hidden=(1,))
    with torch.no_grad():
        d1.trunk[0].weight.copy_(torch.tensor([[1.0, 0.0, 0.0]]))
        d1.trunk[0].bias.zero_()
        d1.logit.weight.fill_(3.0)
        d1.logit.bias.zero_()
    _set_normaliser(d1)
    g = torch.Generator().manual_seed(0)
    real = _raw([[1.0, 0.5 * i, -0.25 * i] for i in range(16)])
    fake = _raw([[-1.0, -0.5 * i, 0.1 * i] for i in range(16)])
    _, stats = discriminator_objective(d1, real, fake, "wasserstein", 10.0, 0.0, 0.0, generator=g)
    on = int((torch.rand(16, generator=torch.Generator().manual_seed(0)) > 0.5).sum())  # the same alpha draws
    assert 0 < on < 16
    assert stats["disc/grad_penalty"] == pytest.approx((4.0 * on + 1.0 * (16 - on)) / 16, rel=1e-6)
    with pytest.raises(ConfigError, match="loss"):
        discriminator_objective(d, _raw(z_real), _raw(z_fake), "hinge")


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
