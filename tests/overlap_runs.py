"""Shared by the overlap tests (``overlap_updates``, ``overlap_rollout``, ``overlap_discriminator``): small
toy-style trainers, their parameters, and one run three ways (twice straight, once killed halfway and resumed)."""

import torch

from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

SMALL = {"num_envs": 32, "rollout_steps": 16, "ppo.epochs": 2, "ppo.minibatches": 2}
ITERATION = 32 * 16
"""Env steps of one iteration at :data:`SMALL`."""


def params(t: Trainer) -> list[torch.Tensor]:
    """Copies of the policy's and the discriminators' parameters."""
    return [p.detach().clone() for p in (*t.policy.parameters(), *t.prior.discs.parameters())]


def straight_again_resumed(tmp_path, iterations: int, half: int, seed: int, **kw) -> tuple[Trainer, Trainer, Trainer]:
    """toy-style at ``SMALL`` and ``kw`` trained ``iterations`` twice from scratch, and once ``half`` of them with a
    run directory, then resumed from its checkpoint to the end."""
    cfg = make_config("toy-style", steps=ITERATION * iterations, seed=seed, **SMALL, **kw)
    straight, again = Trainer(cfg), Trainer(cfg)
    straight.train(progress=False)
    again.train(progress=False)
    Trainer(make_config("toy-style", steps=ITERATION * half, seed=seed, **SMALL, **kw), tmp_path / "run").train(
        progress=False
    )
    resumed = Trainer.resume(tmp_path / "run", total_steps=ITERATION * iterations)
    resumed.train(progress=False)
    return straight, again, resumed
