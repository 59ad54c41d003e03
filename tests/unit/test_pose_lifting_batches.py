"""The pose demo's variants fine-tune on the same supervised minibatches, whatever their prior draws."""

import torch

from ampkit.structured.lifting import PoseDemoConfig, TemporalLifter, _train
from ampkit.structured.loss import AMPLoss, AMPLossConfig
from ampkit.structured.priors import PerJointGRUPrior


def test_a_prior_draws_none_of_the_supervised_minibatches():
    torch.manual_seed(0)
    nj, t = 3, 8
    cfg = PoseDemoConfig(batch=4, gp_every=2)
    target, inputs = torch.randn(32, t, nj, 3), torch.randn(32, t, nj, 2)
    real = torch.randn(16, t, nj, 3)
    picks: dict[str, list[torch.Tensor]] = {}
    for name in ("supervised", "per_joint"):
        model = TemporalLifter(nj, 16)
        seen = picks.setdefault(name, [])
        forward = model.forward
        model.forward = lambda x, forward=forward, seen=seen: (seen.append(x.clone()), forward(x))[1]  # type: ignore[method-assign]
        g = torch.Generator().manual_seed(5)
        if name == "supervised":
            _train(cfg, model, (target, inputs), 3, 1e-3, g, lambda: None)
        else:
            amp = AMPLoss(PerJointGRUPrior(nj, 12, 8), nj, AMPLossConfig(), parents=[-1, 0, 1])
            amp.fit_normaliser(real)
            step = (torch.optim.Adam(amp.parameters(), lr=1e-3), torch.Generator().manual_seed(6))
            _train(cfg, model, (target, inputs), 3, 1e-3, g, lambda: None, amp, real, None, step)
    assert len(picks["supervised"]) == len(picks["per_joint"]) == 3
    for a, b in zip(picks["supervised"], picks["per_joint"], strict=True):
        assert torch.equal(a, b)  # the same windows of the supervised set, step by step
