"""What a run's config keeps of the paths it was given, and the early-termination default read from a clip's name."""

from __future__ import annotations

from ampkit.envs.character_config import CharacterEnvConfig, falls_end_episodes
from ampkit.train.commands import absolute_paths


def test_clip_and_robot_files_become_absolute_and_shipped_names_stay(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "clips").mkdir()
    (tmp_path / "clips" / "pace.npz").write_bytes(b"")
    given = {
        "clips": ("clips/pace.npz", "humanoid3d_walk"),
        "env_config.clips": ("./clips/../clips/pace.npz",),
        "env_config.styles.pace.clips": ("clips/pace.npz", "dog_trot_planted"),
        "env_config.character": "robot/my.toml",  # a robot file need not exist yet to be made absolute
        "ppo.gamma": 0.95,
    }
    got = absolute_paths(given)
    pace = str(tmp_path / "clips" / "pace.npz")
    assert got == {
        "clips": (pace, "humanoid3d_walk"),
        "env_config.clips": (pace,),
        "env_config.styles.pace.clips": (pace, "dog_trot_planted"),
        "env_config.character": str(tmp_path / "robot" / "my.toml"),
        "ppo.gamma": 0.95,
    }
    assert given["clips"] == ("clips/pace.npz", "humanoid3d_walk")  # the caller's dict is left as it was
    assert absolute_paths({"env_config.character": "humanoid"}) == {"env_config.character": "humanoid"}


def test_early_termination_default_reads_the_clip_name_not_its_folders():
    assert falls_end_episodes("/home/u/controller_tests/walk.npz")  # "roll" in a folder name: still on
    assert not falls_end_episodes("humanoid3d_roll") and not falls_end_episodes("runs/x/My_GetUp.npz")
    assert not falls_end_episodes("humanoid3d_crawl.txt") and falls_end_episodes("dog_trot_planted")
    cfg = CharacterEnvConfig(clips=("/data/crawl_set/humanoid3d_walk.txt", "humanoid3d_getup_facedown"))
    assert cfg.termination_flags() == (True, False)
