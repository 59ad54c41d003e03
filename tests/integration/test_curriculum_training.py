"""A curriculum in real training: passing the threshold widens the heading task's sampled speeds; resume keeps it."""

import json

import pytest
import torch

from ampkit.envs.curriculum import CurriculumConfig
from ampkit.envs.randomization import Range
from ampkit.errors import ConfigError
from ampkit.train.recipes import make_config
from ampkit.train.sweep import write_sweep
from ampkit.train.trainer import Trainer

SMALL = {
    "num_envs": 16, "rollout_steps": 4, "threads": 1, "eval_every": 0, "checkpoint_every": 100,
    "keep_checkpoints": 0, "ppo.minibatches": 2, "ppo.epochs": 1, "ppo.actor_hidden": (32,),
    "ppo.critic_hidden": (32,), "amp.hidden": (32,),
}  # fmt: skip
ITER = 16 * 4


def _curriculum(threshold: float, step: float = 0.5) -> CurriculumConfig:
    # reward/task of the heading task lies in (0, 1]: threshold 0 is always passed, 2 never.
    return CurriculumConfig(
        start=Range(0.5, 1.0), end=Range(0.5, 3.0), threshold=threshold, step=step, ema=0.0, patience=0,
        metric="reward/task", target="task.speed_range",
    )  # fmt: skip


def _drawn_speeds(trainer: Trainer) -> torch.Tensor:
    """New heading goals for every env, drawn through the task's own sampler."""
    env = trainer.env
    env.task.reset(torch.arange(env.num_envs), env.state.root_pos[:, :2], env.heading(env.state))
    return env.task.target_speed.clone()


def test_passing_the_threshold_widens_the_sampled_speeds_and_is_logged(tmp_path):
    easy = Trainer(make_config("humanoid-heading", steps=3 * ITER, curriculum=_curriculum(0.0), **SMALL), tmp_path)
    # Level 0 from the start: the env's own range (0.5, 1.5) is replaced by the curriculum's (0.5, 1.0).
    assert float(easy.env.task.target_speed.max()) <= 1.0 and easy.env.task.cfg.speed_range == (0.5, 1.0)
    easy.train(progress=False)
    assert easy.curriculum is not None and easy.curriculum.level == 1.0  # 0 -> 0.5 -> 1.0, then capped
    assert easy.env.task.cfg.speed_range == (0.5, 3.0)
    speeds = _drawn_speeds(easy)
    assert float(speeds.min()) >= 0.5 and float(speeds.max()) <= 3.0 and float(speeds.max()) > 1.5
    logs = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["curriculum/level"] for r in logs] == [0.5, 1.0, 1.0]
    assert [r["curriculum/high"] for r in logs] == [2.0, 3.0, 3.0] and all(r["curriculum/low"] == 0.5 for r in logs)

    hard = Trainer(make_config("humanoid-heading", steps=3 * ITER, curriculum=_curriculum(2.0), **SMALL))
    stats = hard.train(progress=False)
    assert hard.curriculum is not None and hard.curriculum.level == 0.0 and stats["curriculum/high"] == 1.0
    assert float(_drawn_speeds(hard).max()) <= 1.0  # never passed: still the easy range


def test_resumed_run_keeps_the_level_and_continues_exactly(tmp_path):
    cur = _curriculum(0.0, step=0.25)
    straight = Trainer(make_config("humanoid-heading", steps=4 * ITER, seed=2, curriculum=cur, **SMALL))
    straight.train(progress=False)
    Trainer(make_config("humanoid-heading", steps=2 * ITER, seed=2, curriculum=cur, **SMALL), tmp_path).train(
        progress=False
    )
    resumed = Trainer.resume(tmp_path, total_steps=4 * ITER)
    assert resumed.cfg.curriculum == cur  # the config came back from config.json, Ranges and all
    assert resumed.curriculum is not None and resumed.curriculum.level == 0.5  # not back to 0
    assert resumed.env.task.cfg.speed_range == (0.5, 1.0 + 0.5 * (3.0 - 1.0))
    resumed.train(progress=False)
    assert straight.curriculum is not None and resumed.curriculum.level == straight.curriculum.level == 1.0
    assert torch.equal(resumed.env.task.target_speed, straight.env.task.target_speed)
    for a, b in zip(resumed.policy.parameters(), straight.policy.parameters(), strict=True):
        assert torch.equal(a, b)


def test_curriculum_config_errors():
    with pytest.raises(ConfigError, match="CurriculumConfig.target"):
        CurriculumConfig(start=Range(0, 1), end=Range(0, 2), threshold=1.0, target="task.gravity")
    toy = make_config("toy-style", steps=64 * 32, curriculum=_curriculum(0.0))
    with pytest.raises(ConfigError, match="no ranges to widen"):
        Trainer(toy)
    bad = make_config(
        "humanoid-heading", steps=ITER, curriculum=CurriculumConfig(Range(0.5, 1), Range(0.5, 2), 0.0, metric="x/y"),
        **SMALL,
    )  # fmt: skip
    with pytest.raises(ConfigError, match="'x/y' is not a training statistic"):
        Trainer(bad).train(progress=False)
    with pytest.raises(ConfigError, match="never sees eval/ keys"):
        CurriculumConfig(Range(0.5, 1), Range(0.5, 2), 0.0, metric="eval/fall_rate")


def test_a_metric_logged_every_few_iterations_drives_the_curriculum_only_when_it_is_there(tmp_path):
    # train/style_distance is a distance >= 0: threshold 1e9 with lower-is-better passes at every update
    cur = CurriculumConfig(start=Range(0.5, 1.0), end=Range(0.5, 3.0), threshold=1e9, step=0.25, ema=0.0,
                           patience=0, higher_is_better=False, metric="train/style_distance")  # fmt: skip
    t = Trainer(make_config("humanoid-heading", steps=5 * ITER, curriculum=cur, style_distance_every=2, **SMALL),
                tmp_path)  # fmt: skip
    t.train(progress=False)
    logs = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert ["train/style_distance" in r for r in logs] == [True, False, True, False, True]
    assert [r["curriculum/level"] for r in logs] == [0.25, 0.25, 0.5, 0.5, 0.75]  # advances at iterations 0, 2, 4


def test_sweep_table_reports_safety_terms(tmp_path):
    rows = [
        {"w_style": w, "w_task": 1 - w, "style_distance": 10.0 - w, "task_return": 5.0 + w, "episode_length": 30.0,
         "fall_rate": 0.5, "safety/torque": 1e5 * (1 + w), "safety/reward": -0.5 - w}
        for w in (0.2, 0.8)
    ]  # fmt: skip
    write_sweep(rows, tmp_path)
    lines = (tmp_path / "sweep.md").read_text().splitlines()
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    assert head[-2:] == ["safety/reward", "safety/torque"]
    assert [c.strip() for c in lines[2].strip("|").split("|")][-2:] == ["-0.7", "1.2e+05"]
