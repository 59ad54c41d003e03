"""Safety rewards in the character environment: reward = task reward + hand-computed weighted terms; exact resume."""

import math

import pytest
import torch

from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
from ampkit.envs.randomization import DomainRandomizationConfig, Range
from ampkit.envs.safety import SafetyRewardConfig
from ampkit.envs.tasks import TaskConfig
from ampkit.errors import ConfigError

# Every weight non-zero; a low stumble ratio so that stumbles actually happen in a few steps.
SAFETY = SafetyRewardConfig(
    torque=1e-5, action_rate=0.01, foot_impact=1e-3, stumble=0.5, foot_clearance=1.0, stumble_ratio=0.1
)
TERMS = ("torque", "action_rate", "foot_impact", "stumble", "foot_clearance")


def _env(safety, n=6, seed=3):
    cfg = CharacterEnvConfig(threads=1, task=TaskConfig(name="heading"), safety=safety)
    return CharacterEnv(n, seed, cfg)


def _hand_terms(r, prev_r, a, prev_a, s: SafetyRewardConfig) -> dict[str, torch.Tensor]:
    """The five penalties written out from their definitions."""
    fz, fz_prev = r.foot_force[..., 2], prev_r.foot_force[..., 2]
    horizontal = (r.foot_force[..., 0] ** 2 + r.foot_force[..., 1] ** 2).sqrt()
    short = torch.relu(s.clearance_height - r.foot_height)
    return {
        "torque": (r.joint_torque**2).sum(1),
        "action_rate": ((a - prev_a) ** 2).sum(1),
        "foot_impact": torch.relu(fz - fz_prev).sum(1),
        "stumble": (horizontal > s.stumble_ratio * fz.abs()).float().sum(1),
        "foot_clearance": (short**2 * r.foot_speed).sum(1),
    }


def test_safety_reward_is_task_reward_plus_weighted_terms_and_every_term_is_logged():
    plain, safe = _env(None), _env(SAFETY)
    plain.reset()
    safe.reset()
    assert plain.sim.has_readouts is False and safe.sim.has_readouts is True
    g = torch.Generator().manual_seed(0)
    prev_r = safe.sim.readouts()
    prev_a = torch.zeros(6, safe.action_dim)  # no previous action after a reset
    seen = dict.fromkeys(TERMS, 0.0)
    for _ in range(8):
        a = 0.4 * torch.randn(6, safe.action_dim, generator=g)
        _, r0, d0, x0 = plain.step(a)
        _, r1, d1, x1 = safe.step(a)
        assert torch.equal(d0, d1) and "safety/torque" not in x0
        if d1.any():  # reset envs read the new episode's state; keep the comparison to clean steps
            break
        r = safe.sim.readouts()
        terms = _hand_terms(r, prev_r, a, prev_a, SAFETY)
        penalty = sum(getattr(SAFETY, k) * terms[k] for k in TERMS)
        torch.testing.assert_close(r1, r0 - penalty, rtol=1e-5, atol=1e-5)
        for k in TERMS:
            torch.testing.assert_close(x1[f"safety/{k}"], terms[k].mean(), rtol=1e-5, atol=1e-6)
            seen[k] += float(terms[k].sum())
        torch.testing.assert_close(x1["safety/reward"], -penalty.mean(), rtol=1e-5, atol=1e-6)
        prev_r, prev_a = r, a
    assert all(v > 0 for v in seen.values()), seen  # every term was exercised
    assert float(safe.prev_foot_force.sum()) > 100.0  # feet were loaded (N)


def test_safety_state_resumes_exactly():
    env = _env(SAFETY, n=4, seed=5)
    env.reset()
    g = torch.Generator().manual_seed(1)
    actions = [0.3 * torch.randn(4, env.action_dim, generator=g) for _ in range(10)]
    for a in actions[:4]:
        env.step(a)
    saved = env.state_dict()
    assert {"prev_actions", "prev_foot_force"} <= set(saved)
    want = [env.step(a)[1] for a in actions[4:]]
    other = _env(SAFETY, n=4, seed=99)  # another seed: everything must come from the state
    other.load_state_dict(saved)
    got = [other.step(a)[1] for a in actions[4:]]
    for w, r in zip(want, got, strict=True):
        assert torch.equal(w, r)


def test_curriculum_range_setter():
    env = _env(None, n=64)
    env.set_curriculum_range("task.speed_range", Range(2.0, 3.0))
    env.task.reset(torch.arange(64), torch.zeros(64, 2), torch.zeros(64))
    assert float(env.task.target_speed.min()) >= 2.0 and float(env.task.target_speed.max()) <= 3.0
    assert env.cfg.task.speed_range == (2.0, 3.0)
    env.set_curriculum_range("task.goal_angle", Range(-0.25, 0.25))  # goals around the facing from now on
    facing = torch.linspace(-3.0, 3.0, 64)
    env.task.reset(torch.arange(64), torch.zeros(64, 2), facing)
    ahead = (env.task.target_dir * torch.stack((facing.cos(), facing.sin()), dim=-1)).sum(-1)
    assert float(ahead.min()) >= math.cos(0.25) - 1e-6 and env.cfg.task.goal_angle == (-0.25, 0.25)
    with pytest.raises(ConfigError, match="does not randomise friction"):
        env.set_curriculum_range("randomization.friction", Range(0.5, 1.0))
    with pytest.raises(ConfigError, match="choose one of"):
        env.set_curriculum_range("task.nothing", Range(0.5, 1.0))
    with pytest.raises(ConfigError, match="the heading task draws no such goal; it needs a location task"):
        env.set_curriculum_range("task.location_radius", Range(1.0, 2.0))  # it would have changed nothing
    rand = DomainRandomizationConfig(friction=Range(1.0, 1.0))
    icy = CharacterEnv(64, 0, CharacterEnvConfig(threads=1, randomization=rand))
    assert torch.equal(icy.rand.friction, torch.ones(64))
    icy.set_curriculum_range("randomization.friction", Range(0.2, 0.4))
    icy.reset()  # redrawn at reset, from the new range, and written into the models
    f = icy.rand.friction
    assert float(f.min()) >= 0.2 and float(f.max()) <= 0.4 and float(f.std()) > 0.03
    assert abs(float(icy.sim.batch.expand("geom_friction")[:, 0, 0].mean()) - float(f.mean())) < 1e-6
    with pytest.raises(ConfigError, match="the imitate task draws no such goal; it needs a heading or location"):
        icy.set_curriculum_range("task.speed_range", Range(1.0, 2.0))
    with pytest.raises(ConfigError, match=r"does not push \(randomization.push_interval_s is None\)"):
        icy.set_curriculum_range("randomization.push_velocity", Range(0.0, 1.0))  # a range with no pushes


def test_trainer_and_evaluation_log_every_safety_term():
    from ampkit.train.recipes import make_config
    from ampkit.train.rollout import evaluate_policy
    from ampkit.train.trainer import Trainer

    small = {"num_envs": 8, "rollout_steps": 4, "threads": 1, "eval_every": 0, "ppo.minibatches": 2,
             "ppo.epochs": 1, "ppo.actor_hidden": (32,), "ppo.critic_hidden": (32,), "amp.hidden": (32,)}  # fmt: skip
    cfg = make_config("humanoid-heading", steps=8 * 4, **small)
    trainer = Trainer(cfg, env=_env(SAFETY, n=8))
    for stats in (trainer.iterate(), evaluate_policy(trainer.policy, _env(SAFETY, n=4, seed=8), num_steps=6)):
        assert {f"safety/{k}" for k in TERMS} | {"safety/reward"} <= set(stats)
        assert stats["safety/torque"] > 1e3  # (N m)^2: the servos work against gravity
        # The logged reward is the weighted sum of the logged terms (means are linear).
        weighted = sum(getattr(SAFETY, k) * stats[f"safety/{k}"] for k in TERMS)
        assert stats["safety/reward"] == pytest.approx(-weighted, rel=1e-5)
