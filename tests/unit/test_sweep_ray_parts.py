"""The Ray backend's own parts, at the boundary with Ray: what a trial asks for, and where it runs from."""

import os

import pytest

from ampkit.errors import ConfigError
from ampkit.train import sweep_ray
from ampkit.train.sweep import TrialSpec


class Nodes:
    """A stand-in for the ``ray`` module's ``nodes()`` (a cluster's node table, as Ray reports it)."""

    def __init__(self, *resources, dead=()):
        self.table = [{"Alive": True, "Resources": r} for r in resources]
        self.table += [{"Alive": False, "Resources": r} for r in dead]

    def nodes(self):
        return self.table


def test_a_trial_asks_for_the_largest_live_nodes_cpus_and_a_gpu_only_for_cuda():
    # it asked for the driver's os.cpu_count(): on a 64-core driver with 16-CPU nodes no trial could be placed
    assert sweep_ray.trial_resources(Nodes({"CPU": 2.0}), gpu=False) == {"cpu": 2.0}
    cluster = Nodes({"CPU": 16.0, "GPU": 1.0}, {"CPU": 32.0}, dead=({"CPU": 64.0},))
    assert sweep_ray.trial_resources(cluster, gpu=False) == {"cpu": 32.0}
    assert sweep_ray.trial_resources(cluster, gpu=True) == {"cpu": 16.0, "gpu": 1.0}  # the GPU node can take it
    with pytest.raises(ConfigError, match="no Ray node has a GPU; use device=cpu"):
        sweep_ray.trial_resources(Nodes({"CPU": 8.0}), gpu=True)


def test_a_trial_runs_from_the_drivers_directory_not_tunes_trial_directory(tmp_path, monkeypatch):
    # Tune starts each worker in its trial's own directory, so a relative clip path given to the sweep broke
    tune = pytest.importorskip("ray.tune")
    seen, reported = [], []
    monkeypatch.setattr(sweep_ray, "run_trial", lambda spec, progress, say: seen.append((os.getcwd(), progress))
                        or {"style_distance": 1.0})  # fmt: skip
    monkeypatch.setattr(tune, "report", reported.append)
    driver, trial = tmp_path / "driver", tmp_path / "trial"
    driver.mkdir()
    trial.mkdir()
    monkeypatch.chdir(trial)
    spec = TrialSpec("toy-style", 0.5, 0, 10, tmp_path / "w0.50")
    sweep_ray.ray_trial({"trial": "w0.50"}, {"w0.50": spec}, cwd=str(driver), progress=True)
    assert seen == [(str(driver), True)]
    assert reported == [{"style_distance": 1.0, "row": {"style_distance": 1.0}, "notes": []}]
