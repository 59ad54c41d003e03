import math

import torch

from ampkit.adversarial import losses as L


def _bce(p, y):
    return -(y * math.log(p) + (1 - y) * math.log(1 - p))


def sig(x):
    return 1 / (1 + math.exp(-x))


def test_bce_discriminator_hand_values():
    real = torch.tensor([2.0, -1.0])
    fake = torch.tensor([0.5, -3.0, 1.0])
    want_real = (_bce(sig(2.0), 1) + _bce(sig(-1.0), 1)) / 2
    want = want_real + (_bce(sig(0.5), 0) + _bce(sig(-3.0), 0) + _bce(sig(1.0), 0)) / 3
    assert abs(L.bce_discriminator_loss(real, fake).item() - want) < 1e-6
    # Shape [B, 1] gives the same value.
    assert abs(L.bce_discriminator_loss(real[:, None], fake[:, None]).item() - want) < 1e-6


def test_bce_matches_torch_reference():
    g = torch.Generator().manual_seed(0)
    real, fake = torch.randn(7, 1, generator=g), torch.randn(5, 1, generator=g)
    bce = torch.nn.functional.binary_cross_entropy_with_logits
    want = bce(real, torch.ones_like(real)) + bce(fake, torch.zeros_like(fake))
    assert torch.allclose(L.bce_discriminator_loss(real, fake), want, atol=1e-6)


def test_bce_generator_hand_value():
    fake = torch.tensor([0.0, 1.0])
    want = (math.log(2.0) + (-math.log(sig(1.0)))) / 2
    assert abs(L.bce_generator_loss(fake).item() - want) < 1e-6


def test_bce_stable_at_large_logits():
    out = L.bce_discriminator_loss(torch.tensor([100.0]), torch.tensor([-100.0]))
    assert torch.isfinite(out) and out.item() < 1e-30 + 1e-6


def test_lsgan_targets_are_plus_minus_one_by_default():
    # Perfect discriminator at +1/-1 has zero loss; 0/1 outputs (the VIBE targets) do not.
    assert L.lsgan_discriminator_loss(torch.tensor([1.0, 1.0]), torch.tensor([-1.0])).item() == 0.0
    assert L.lsgan_discriminator_loss(torch.tensor([1.0]), torch.tensor([0.0])).item() == 1.0
    # hand value: real [0.5] -> (0.5-1)^2 = 0.25; fake [0, -2] -> ((0+1)^2 + (-2+1)^2)/2 = 1
    assert abs(L.lsgan_discriminator_loss(torch.tensor([0.5]), torch.tensor([0.0, -2.0])).item() - 1.25) < 1e-7


def test_lsgan_vibe_targets():
    real, fake = torch.tensor([1.0, 0.0]), torch.tensor([0.0, 0.5])
    # real: ((0)^2 + 1^2)/2 = 0.5 ; fake: (0 + 0.25)/2 = 0.125
    got = L.lsgan_discriminator_loss(real, fake, real_target=1.0, fake_target=0.0)
    assert abs(got.item() - 0.625) < 1e-7


def test_lsgan_gradient_pushes_fake_to_minus_one():
    fake = torch.tensor([0.0], requires_grad=True)
    L.lsgan_discriminator_loss(torch.tensor([1.0]), fake).backward()
    # d/dfake (fake + 1)^2 = 2 (fake + 1) = 2 at 0: gradient descent moves fake towards -1.
    assert fake.grad is not None and abs(fake.grad.item() - 2.0) < 1e-7


def test_lsgan_generator():
    assert abs(L.lsgan_generator_loss(torch.tensor([0.0, 3.0])).item() - (1 + 4) / 2) < 1e-7
    assert abs(L.lsgan_generator_loss(torch.tensor([0.0]), real_target=2.0).item() - 4.0) < 1e-7


def test_wasserstein():
    real, fake = torch.tensor([1.0, 3.0]), torch.tensor([0.5, -0.5, 1.5])
    assert abs(L.wasserstein_discriminator_loss(real, fake).item() - (0.5 - 2.0)) < 1e-7
    assert abs(L.wasserstein_generator_loss(fake).item() + 0.5) < 1e-7
