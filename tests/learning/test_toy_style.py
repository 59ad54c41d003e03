"""AMP learns the reference style on ``toy-style``; task-only PPO with the same budget does not."""

import pytest
import torch

from ampkit.envs import get_env
from ampkit.envs.toy_style import ToyStyleEnv
from ampkit.train.recipes import make_config
from ampkit.train.rollout import evaluate_policy
from ampkit.train.trainer import Trainer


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


def _train_and_eval(**overrides):
    cfg = make_config("toy-style", seed=0, **overrides)
    trainer = Trainer(cfg)
    trainer.train(progress=False)
    ev = evaluate_policy(trainer.policy, get_env("toy-style").make(64, 999))
    ev["zigzag"] = _zigzag_fraction(trainer.policy)
    ev["steps"] = trainer.steps
    return ev


@pytest.fixture(scope="module")
def task_only():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    ev = _train_and_eval(**{"amp.enabled": False})
    torch.set_num_threads(n)
    print(
        f"\ntask-only  steps={ev['steps']} style_distance={ev['style_distance']:.3f} "
        f"task_return={ev['task_return']:.2f} zigzag={ev['zigzag']:.2f}"
    )
    assert ev["task_return"] > 60.0  # the baseline really solves the task (max 100)
    assert ev["zigzag"] < 0.2  # and, left to itself, does not zig-zag
    return ev


@pytest.mark.parametrize(
    "name,overrides",
    [
        ("bce+gail", {}),  # the defaults
        # the paper's form: slow (a second 1.5-minute training; the LSGAN losses and reward are unit-tested)
        pytest.param("lsgan+-1", {"amp.loss": "lsgan", "amp.reward_kind": "lsgan"}, marks=pytest.mark.slow),
    ],
)
def test_amp_matches_reference_style_while_solving_the_task(task_only, name, overrides):
    amp = _train_and_eval(**overrides)
    print(
        f"\nAMP {name} steps={amp['steps']} style_distance={amp['style_distance']:.3f} "
        f"task_return={amp['task_return']:.2f} zigzag={amp['zigzag']:.2f} "
        f"(task-only style_distance={task_only['style_distance']:.3f}, task_return={task_only['task_return']:.2f})"
    )
    # measured 12.7 against 1231 (0.010x, README); 0.05x leaves a 5x margin for seeds (was 0.5x)
    assert amp["style_distance"] <= 0.05 * task_only["style_distance"]
    assert amp["task_return"] >= 0.8 * task_only["task_return"]
    assert amp["zigzag"] > 0.8  # the style itself, read off the motion


def test_seeded_training_is_reproducible():
    def params(seed):
        t = Trainer(make_config("toy-style", steps=3 * 64 * 32, seed=seed))
        t.train(progress=False)
        return torch.cat([p.detach().flatten() for p in [*t.policy.parameters(), *t.prior.parameters()]])

    a, b, c = params(7), params(7), params(8)
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
