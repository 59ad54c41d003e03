"""quadruped-robust: the robustness recipe (randomisation, safety, curriculum, style weight) wired end to end."""

import math

import torch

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


def test_quadruped_robust_trains_and_logs_safety_and_curriculum():
    cfg = make_config("quadruped-robust", num_envs=8, rollout_steps=8, threads=1,
                      **{"ppo.actor_hidden": (32,), "ppo.critic_hidden": (32,), "amp.hidden": (32,)})  # fmt: skip
    env = make_env("quadruped-robust", 8, 0, threads=1)
    trainer = Trainer(cfg, env=env)
    stats = [trainer.iterate() for _ in range(2)][-1]
    assert stats["curriculum/level"] == 0.0  # 16 steps cannot pass a 150-step episode threshold
    assert (stats["curriculum/low"], stats["curriculum/high"]) == (0.1, 0.3)
    for term in ("torque", "action_rate", "foot_impact", "stumble", "foot_clearance"):
        assert math.isfinite(stats[f"safety/{term}"]) and stats[f"safety/{term}"] >= 0.0
    assert stats["safety/torque"] > 0.0 and stats["safety/reward"] < 0.0
    # the randomised frictions of the 8 envs differ and lie in the configured range
    fr = env.rand.friction
    assert fr.min() >= 0.5 and fr.max() <= 1.25 and torch.unique(fr).numel() == 8
