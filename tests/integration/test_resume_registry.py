"""Exact resume for every registered environment (issue 13): straight run == interrupted + resumed, bit for bit."""

import pytest
import torch

from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer
from conftest import registered_env_params

SMALL = {"num_envs": 4, "rollout_steps": 8, "ppo.minibatches": 2, "ppo.epochs": 1, "threads": 1,
         "ppo.actor_hidden": (16,), "ppo.critic_hidden": (16,), "amp.hidden": (16,), "amp.replay_capacity": 128,
         "keep_checkpoints": 0, "eval_every": 0}  # fmt: skip


def _tensors(t: Trainer) -> list[torch.Tensor]:
    out = [p.detach().clone() for p in t.policy.parameters()] + [t.policy.obs_norm.mean.clone()]
    if t.prior is not None:
        out += [v.detach().clone() for v in t.prior.discs.state_dict().values()]
        out += [b.data.clone() for b in t.prior.replays.values()]
    return out


# toy-style is covered by test_resume.py::test_resume_equals_uninterrupted_toy (longer, with snapshots)
@pytest.mark.parametrize("env", registered_env_params(exclude=("toy-style",)))
def test_resume_is_exact_for_every_registered_env(tmp_path, env):
    # toy episodes last up to 100 steps: 64-step rollouts make episodes end (and style commands redraw)
    # before the interruption, so state that only changes at resets is covered too
    small = {**SMALL, "rollout_steps": 64} if env.startswith("toy") else SMALL
    per_iter = small["num_envs"] * small["rollout_steps"]
    straight = Trainer(make_config(env, steps=4 * per_iter, seed=5, **small))
    straight.train(progress=False)
    Trainer(make_config(env, steps=2 * per_iter, seed=5, **small), tmp_path / "run").train(progress=False)
    resumed = Trainer.resume(tmp_path / "run", total_steps=4 * per_iter)
    assert resumed.iteration == 2
    resumed.train(progress=False)
    a, b = _tensors(straight), _tensors(resumed)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert torch.equal(x, y), f"{env}: resumed parameters differ by {float((x - y).abs().max()):.3g}"
    sa, sb = straight.env.state_dict(), resumed.env.state_dict()
    for k, v in sa.items():
        if isinstance(v, torch.Tensor):  # generator states included
            assert torch.equal(v, sb[k]), f"{env}: env state {k} differs after resume"
