"""benchmarks/update_kernels.py: the gradient penalty written out for a ReLU MLP equals autograd's double backward."""

import pytest
import torch

from ampkit.adversarial.config import AMPConfig
from ampkit.adversarial.networks import Discriminator
from ampkit.adversarial.objective import discriminator_objective
from bench_modules import benchmark_module

kern = benchmark_module("update_kernels")


@pytest.mark.parametrize("loss", ["bce", "lsgan"])
def test_written_out_objective_matches_the_library_in_value_and_gradients(loss):
    amp = AMPConfig(hidden=(32, 16, 8), loss=loss, grad_penalty=10.0, logit_reg=0.05, weight_decay=1e-4)
    g = torch.Generator().manual_seed(3)
    real, fake = (
        torch.randn(64, 12, generator=g, dtype=torch.float64),
        torch.randn(64, 12, generator=g, dtype=torch.float64),
    )
    torch.manual_seed(0)
    disc = Discriminator(12, amp.hidden).double()
    disc.normalizer.update(torch.cat((real, fake)))
    lib = discriminator_objective(disc, real, fake, loss, amp.grad_penalty, amp.logit_reg, amp.weight_decay)[0]
    mine = kern.written_out_objective(disc, real, fake, amp)
    assert float(mine.detach()) == pytest.approx(float(lib.detach()), rel=1e-12)
    params = list(disc.parameters())
    for a, b in zip(torch.autograd.grad(lib, params), torch.autograd.grad(mine, params), strict=True):
        assert torch.allclose(a, b, rtol=1e-10, atol=1e-12)
