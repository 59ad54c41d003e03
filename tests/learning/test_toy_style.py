"""AMP learns the reference style on ``toy-style``; task-only PPO with the same budget does not."""

import pytest
import torch

from ampkit.envs import get_env
from ampkit.envs.toy_style import ToyStyleEnv
from ampkit.train.commands import make_config
from ampkit.train.trainer import Trainer, evaluate_policy


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _zigzag_fraction(policy, seed=321):
    """Fraction of steps whose turn has the opposite sign of the previous one and > 45 degrees."""
    env = ToyStyleEnv(64, seed=seed)
    obs = env.reset()
    hits = []
    for _ in range(100):
        with torch.no_grad():
            a, _, _ = policy.act(obs, deterministic=True)
        obs, _, _, extras = env.step(a)
        w = extras["amp_obs"].reshape(-1, 2, 2)
        turn_now = torch.atan2(w[:, 0, 1], w[:, 0, 0])
        turn_before = torch.atan2(w[:, 1, 1], w[:, 1, 0])
        hits.append((turn_now * turn_before < 0) & (turn_now.abs() > torch.pi / 4))
    return torch.cat(hits).float().mean().item()


def test_amp_matches_reference_style_while_solving_the_task():
    results = {}
    for name, enabled in (("amp", True), ("task_only", False)):
        cfg = make_config("toy-style", seed=0, **{"amp.enabled": enabled})
        trainer = Trainer(cfg)
        trainer.train(progress=False)
        ev = evaluate_policy(trainer.policy, get_env("toy-style").make(64, 999))
        ev["zigzag"] = _zigzag_fraction(trainer.policy)
        results[name] = ev
        print(f"{name:9s} steps={trainer.steps} style_distance={ev['style_distance']:.3f} "
              f"task_return={ev['task_return']:.2f} zigzag={ev['zigzag']:.2f}")
    amp, task = results["amp"], results["task_only"]
    assert task["task_return"] > 60.0  # the baseline really solves the task (max 100)
    assert amp["style_distance"] <= 0.5 * task["style_distance"]
    assert amp["task_return"] >= 0.8 * task["task_return"]
    assert amp["zigzag"] > 0.8 and task["zigzag"] < 0.2  # the style itself, read off the motion


def test_seeded_training_is_reproducible():
    def params(seed):
        t = Trainer(make_config("toy-style", steps=3 * 64 * 32, seed=seed))
        t.train(progress=False)
        return torch.cat([p.detach().flatten() for p in [*t.policy.parameters(), *t.disc.parameters()]])

    a, b, c = params(7), params(7), params(8)
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
