"""A run directory rebuilds its environment from itself: the whole resolved config travels with the checkpoint."""

import dataclasses
import json

import pytest

import ampkit.envs.registry as registry
from ampkit.train.builders import make_eval_env
from ampkit.train.checkpoint import load_checkpoint
from ampkit.train.config import TrainConfig, from_dict, resolved, to_dict
from ampkit.train.recipes import make_config
from ampkit.train.rollout import character_config
from ampkit.train.trainer import Trainer
from conftest import registered_env_params

SMALL = {"num_envs": 4, "rollout_steps": 4, "ppo.minibatches": 2, "ppo.epochs": 1, "threads": 1,
         "ppo.actor_hidden": (16,), "ppo.critic_hidden": (16,), "amp.hidden": (16,), "amp.replay_capacity": 64,
         "keep_checkpoints": 0, "eval_every": 0, "total_steps": 32}  # fmt: skip


@pytest.mark.parametrize("env", registered_env_params())
def test_every_registered_env_config_round_trips_through_json(env):
    cfg = resolved(make_config(env))
    back = from_dict(TrainConfig, json.loads(json.dumps(to_dict(cfg))))
    assert back == cfg and type(back.env_config) is type(cfg.env_config)


def test_a_run_with_env_overrides_is_rebuilt_from_its_directory_not_the_registry(tmp_path, monkeypatch):
    over = {"env_config.max_episode_seconds": 2.0, "env_config.rsi_prob": 0.0, "env_config.threads": 1}
    cfg = make_config("humanoid-imitate", clips=("humanoid3d_run",), **SMALL, **over)
    Trainer(cfg, tmp_path).train(progress=False)
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["env_config"]["type"] == "CharacterEnvConfig"
    assert saved["env_config"]["clips"] == ["humanoid3d_run"] and saved["env_config"]["max_episode_seconds"] == 2.0
    # The registry changes after the run (a new release, another default clip): the run keeps its own.
    entry = registry.get_env("humanoid-imitate")
    other = dataclasses.replace(entry.env_config, clips=("humanoid3d_walk",), max_episode_seconds=10.0, rsi_prob=0.85)
    monkeypatch.setitem(registry._REGISTRY, "humanoid-imitate", dataclasses.replace(entry, env_config=other))
    (tmp_path / "config.json").unlink()  # the checkpoint alone carries it
    loaded, _ = load_checkpoint(tmp_path)
    assert loaded == resolved(cfg)
    resumed = Trainer.resume(tmp_path)
    env = resumed.env
    assert env.max_episode_length == 60 and env.cfg.rsi_prob == 0.0 and env.cfg.clips == ("humanoid3d_run",)
    assert make_eval_env(loaded, 2, 0).max_episode_length == 60
    assert character_config(loaded).clips == ("humanoid3d_run",)
    # a config without env_config (written before this field existed) still resolves from the registry
    assert resolved(dataclasses.replace(loaded, env_config=None, clips=())).env_config == other
