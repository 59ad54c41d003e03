import torch

from ampkit.nn import RunningNormalizer


def test_running_stats_equal_batch_stats():
    g = torch.Generator().manual_seed(0)
    x = 3.0 + 2.0 * torch.randn(1000, 4, generator=g)
    n = RunningNormalizer(4)
    for chunk in x.split(137):
        n.update(chunk)
    assert torch.allclose(n.mean, x.double().mean(0), atol=1e-10)
    assert torch.allclose(n.var, x.double().var(0, unbiased=False), atol=1e-9)
    assert n.count.item() == 1000


def test_normalise_and_clip():
    n = RunningNormalizer(2, eps=0.0, clip=5.0)
    n.update(torch.tensor([[0.0, 10.0], [2.0, 30.0]]))  # mean (1, 20), var (1, 100)
    out = n(torch.tensor([[3.0, 20.0], [1.0, 1000.0]]))
    assert torch.allclose(out, torch.tensor([[2.0, 0.0], [0.0, 5.0]]))


def test_identity_before_update_and_saved_in_state_dict():
    n = RunningNormalizer(3)
    x = torch.randn(5, 3)
    assert torch.allclose(n(x), x, atol=1e-4)
    n.update(torch.randn(10, 3) + 5)
    m = RunningNormalizer(3)
    m.load_state_dict(n.state_dict())
    assert torch.equal(m(x), n(x))


def test_gradient_flows_through_normaliser():
    n = RunningNormalizer(1, eps=0.0)
    n.update(torch.tensor([[0.0], [4.0]]))  # std 2
    x = torch.tensor([[1.0]], requires_grad=True)
    n(x).sum().backward()
    assert abs(x.grad.item() - 0.5) < 1e-7
