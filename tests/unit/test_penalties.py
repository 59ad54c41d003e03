import torch

from ampkit.adversarial import penalties as P


def test_gradient_penalty_zero_for_constant_discriminator():
    x = torch.randn(6, 4, requires_grad=True)
    logits = 0.0 * x.sum(dim=-1, keepdim=True) + 3.0
    assert P.gradient_penalty(logits, x).item() == 0.0


def test_gradient_penalty_linear_known_value():
    w = torch.tensor([1.0, -2.0, 0.5])
    x = torch.randn(5, 3, requires_grad=True)
    logits = x @ w + 0.7
    # gradient is w for every sample: ||w||^2 = 1 + 4 + 0.25
    assert abs(P.gradient_penalty(logits, x).item() - 5.25) < 1e-6


def test_gradient_penalty_quadratic_per_sample_mean():
    x = torch.tensor([[1.0, 0.0], [0.0, 2.0]], requires_grad=True)
    logits = (x**2).sum(-1)  # grad = 2x -> norms^2 = 4, 16 -> mean 10
    assert abs(P.gradient_penalty(logits, x).item() - 10.0) < 1e-6


def test_gradient_penalty_is_differentiable_wrt_parameters():
    lin = torch.nn.Linear(3, 1)
    x = torch.randn(4, 3, requires_grad=True)
    gp = P.gradient_penalty(lin(x), x)
    gp.backward()
    # d/dW ||W||^2 = 2W
    assert torch.allclose(lin.weight.grad, 2 * lin.weight.detach(), atol=1e-6)


def test_gradient_penalty_on_normalised_inputs_differs_from_raw():
    # a discriminator D(z) = w.z on z = (x - mu) / sigma: grad wrt z is w, wrt x is w / sigma.
    w = torch.tensor([1.0, 1.0])
    sigma = torch.tensor([10.0, 0.1])
    x = torch.randn(3, 2, requires_grad=True)
    z = (x / sigma).detach().requires_grad_(True)
    assert abs(P.gradient_penalty(z @ w, z).item() - 2.0) < 1e-6
    raw = P.gradient_penalty((x / sigma) @ w, x).item()
    assert abs(raw - (0.01 + 100.0)) < 1e-3


def test_gradient_penalty_requires_grad():
    x = torch.randn(2, 2)
    try:
        P.gradient_penalty(x.sum(-1), x)
    except ValueError as e:
        assert "requires_grad" in str(e) or "require grad" in str(e)
    else:
        raise AssertionError("expected ValueError")


def test_wgan_gp_linear():
    w = torch.tensor([3.0, 4.0])  # norm 5 -> (5 - 1)^2 = 16
    x = torch.randn(4, 2, requires_grad=True)
    assert abs(P.wgan_gradient_penalty(x @ w, x).item() - 16.0) < 1e-5


def test_interpolate():
    real, fake = torch.ones(2, 3), torch.zeros(2, 3)
    out = P.interpolate(real, fake, torch.tensor([0.25, 1.0]))
    assert torch.allclose(out, torch.tensor([[0.25] * 3, [1.0] * 3]))


def test_logit_and_weight_decay():
    w = torch.tensor([[1.0, -2.0, 3.0]])
    assert P.logit_regularization(w).item() == 14.0
    assert P.weight_decay_penalty([w, torch.full((2, 2), 0.5)]).item() == 15.0
    assert P.weight_decay_penalty([]).item() == 0.0
