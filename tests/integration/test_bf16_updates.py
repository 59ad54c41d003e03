"""bf16_updates: the discriminator's and PPO's matrix products run in bfloat16, and the update stays close."""

import torch
from torch import nn

from ampkit.train.config import with_overrides
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer


def _dtypes_seen(trainer: Trainer) -> dict[str, set[torch.dtype]]:
    """Hook the first linear layer of the actor and of the discriminator; record their outputs' dtypes."""
    seen: dict[str, set[torch.dtype]] = {"actor": set(), "disc": set()}
    assert trainer.prior is not None
    nets = {"actor": trainer.policy.actor, "disc": trainer.prior.disc(0)}
    for name, net in nets.items():
        first = next(m for m in net.modules() if isinstance(m, nn.Linear))
        first.register_forward_hook(lambda _m, _i, out, name=name: seen[name].add(out.dtype))
    return seen


def _flat(trainer: Trainer) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for p in trainer.policy.parameters()])


def test_updates_run_in_bfloat16_only_when_asked_and_move_the_policy_as_float32_does(tmp_path):
    base = make_config("toy-style", seed=0)
    out = {}
    for bf16 in (False, True):
        t = Trainer(with_overrides(base, {"bf16_updates": bf16}), tmp_path / f"it{bf16}")
        start = _flat(t)
        seen = _dtypes_seen(t)
        t.iterate()
        out[bf16] = (_flat(t) - start, seen)
    (d32, seen32), (d16, seen16) = out[False], out[True]
    assert seen32 == {"actor": {torch.float32}, "disc": {torch.float32}}
    # the rollout's acting passes stay float32; the PPO and discriminator updates' passes are bfloat16
    assert seen16 == {"actor": {torch.float32, torch.bfloat16}, "disc": {torch.float32, torch.bfloat16}}
    assert not torch.equal(d16, d32)
    # 20 Adam steps (5 epochs x 4 minibatches) from the same rollout, each gradient 0.5-1% off float32's
    # (update_kernels.py): the whole update lands within 10% of float32's (6% on 2026-12-24). With autocast's
    # cache of bfloat16 weights on, every step computed at the first step's weights: 320% off.
    assert float((d16 - d32).norm() / d32.norm()) < 0.1
