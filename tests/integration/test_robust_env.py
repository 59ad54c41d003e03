"""quadruped-robust: the robustness recipe (randomisation, safety, curriculum, style weight) wired end to end."""

import numpy as np
import pytest
import torch
from scipy.stats import kstest

from ampkit.envs import get_env, make_env
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer


def test_quadruped_robust_is_the_documented_recipe():
    cfg = make_config("quadruped-robust")
    assert (cfg.amp.w_task, cfg.amp.w_style) == (0.55, 0.45)
    assert cfg.curriculum is not None and cfg.curriculum.target == "task.speed_range"
    env_cfg = get_env("quadruped-robust").env_config
    assert env_cfg.randomization is not None and env_cfg.randomization.friction.low == 0.5
    assert env_cfg.safety is not None and env_cfg.safety.torque == 1e-5
    # the robot trackers' heading kernel: standing still at the curriculum's top speed of 0.8 m/s earns
    # exp(-4 * 0.64) = 0.077 of the full reward (the paper's 0.25 would pay exp(-0.16) = 0.85)
    assert env_cfg.task.speed_kernel == 4.0 and cfg.curriculum.end.high == 0.8


def test_quadruped_robust_trains_and_logs_safety_and_curriculum():
    cfg = make_config("quadruped-robust", num_envs=8, rollout_steps=8, threads=1,
                      **{"ppo.actor_hidden": (32,), "ppo.critic_hidden": (32,), "amp.hidden": (32,)})  # fmt: skip
    env = make_env("quadruped-robust", 8, 0, threads=1)
    steps = []  # (actions, dones, extras) of every env step the trainer takes
    step = env.step

    def recorded(actions):
        out = step(actions)
        steps.append((actions.detach().clone(), out[2].clone(), {k: v for k, v in out[3].items() if "safety" in k}))
        return out

    env.step = recorded
    trainer = Trainer(cfg, env=env)
    stats = [trainer.iterate() for _ in range(2)][-1]
    assert stats["curriculum/level"] == 0.0  # 16 steps cannot pass a 150-step episode threshold
    assert (stats["curriculum/low"], stats["curriculum/high"]) == (0.1, 0.3)
    assert len(steps) == 16
    terms = ("torque", "action_rate", "foot_impact", "stumble", "foot_clearance")
    # Each logged term is the mean over the iteration's 8 steps of the step's mean over the envs ...
    for term in (*terms, "reward"):
        want = sum(float(x[f"safety/{term}"]) for _, _, x in steps[8:]) / 8
        assert stats[f"safety/{term}"] == pytest.approx(want, rel=1e-6), term
    # ... the safety reward is minus the terms' weighted sum (weights of the recipe) ...
    w = get_env("quadruped-robust").env_config.safety
    assert stats["safety/reward"] == pytest.approx(-sum(getattr(w, k) * stats[f"safety/{k}"] for k in terms), rel=1e-5)
    assert stats["safety/torque"] > 0.0
    # ... and the action rate, recomputed from the actions: sum of squared changes of the clipped action
    # from the step before, which is 0 at the start and after a reset.
    clip = get_env("quadruped-robust").env_config.action_clip
    prev, rates = torch.zeros(8, env.action_dim), []
    for a, dones, _ in steps:
        a = a.clamp(-clip, clip)
        rates.append(float((a - prev).square().sum(-1).mean()))
        prev = torch.where(dones[:, None], torch.zeros_like(a), a)
    assert stats["safety/action_rate"] == pytest.approx(sum(rates[8:]) / 8, rel=1e-5)
    # the randomised frictions of the 8 envs differ, lie in the configured range, look uniform over it
    # and are what the simulator uses, on every geom
    fr = env.rand.friction
    assert fr.min() >= 0.5 and fr.max() <= 1.25 and torch.unique(fr).numel() == 8
    assert kstest(fr.double().numpy(), "uniform", args=(0.5, 0.75)).pvalue > 0.01
    sim_fr = env.sim.batch.expanded("geom_friction")[:, :, 0]
    np.testing.assert_allclose(sim_fr, np.broadcast_to(fr.double().numpy()[:, None], sim_fr.shape), rtol=1e-6)


def test_a_reset_to_a_clip_clears_the_delayed_actions_of_the_episode_before():
    # every env's delay drawn as exactly 1 step: the first action after a reset is the zero one (the mean
    # pose), in a reset by reset_to (evaluations) as in one at an episode's end; it was the last episode's
    from ampkit.envs.randomization import DomainRandomizationConfig

    rand = DomainRandomizationConfig(action_delay=(1, 1))
    ctrl = []
    for before in (1.0, 0.0):
        env = make_env("quadruped-robust", 4, 0, threads=1, randomization=rand)
        env.reset()
        for _ in range(2):
            env.step(torch.full((4, env.action_dim), before))
        env.reset_to(torch.arange(4), torch.zeros(4, dtype=torch.long), torch.zeros(4, dtype=torch.float64))
        env.step(torch.zeros(4, env.action_dim))
        ctrl.append(env.sim.state_dict()["ctrl"])
    torch.testing.assert_close(ctrl[0], ctrl[1], rtol=0, atol=0)
