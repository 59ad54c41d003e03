"""``$AMPKIT_PYBULLET_DATA``: clips and characters from a copy of pybullet_data (a machine without pybullet)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from ampkit.characters.spec import DATA_ENV, pybullet_data_path
from ampkit.motion.clip import load_clip


def test_a_copy_of_the_data_folder_serves_the_clips(tmp_path, monkeypatch):
    src = pybullet_data_path()
    (tmp_path / "data/motions").mkdir(parents=True)
    shutil.copytree(src / "humanoid", tmp_path / "humanoid")
    shutil.copy(src / "data/motions/humanoid3d_walk.txt", tmp_path / "data/motions/humanoid3d_walk.txt")
    original = load_clip("humanoid3d_walk")
    monkeypatch.setenv(DATA_ENV, str(tmp_path))
    assert pybullet_data_path() == tmp_path
    copy = load_clip("humanoid3d_walk")
    assert copy.source.startswith(str(tmp_path))
    np.testing.assert_array_equal(copy.dof_pos, original.dof_pos)
    with pytest.raises(Exception, match="humanoid3d_run"):  # only the walk clip was copied
        load_clip("humanoid3d_run")


def test_a_wrong_override_names_the_variable(tmp_path, monkeypatch):
    monkeypatch.setenv(DATA_ENV, str(tmp_path / "nowhere"))
    with pytest.raises(FileNotFoundError, match=r"\$AMPKIT_PYBULLET_DATA=.*nowhere: no such folder"):
        pybullet_data_path()
