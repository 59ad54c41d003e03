"""ONNX export: onnxruntime reproduces the torch policy's deterministic actions."""

from pathlib import Path

import numpy as np
import onnxruntime as ort  # a dev dependency: a missing one fails the suite rather than skipping it
import pytest
import torch

from ampkit.cli import main
from ampkit.errors import ConfigError
from ampkit.export import export_onnx, load_policy


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("export") / "run"
    assert main(["train", "--env", "toy-style", "--steps", "2048", "--run-dir", str(d), "--no-progress"]) == 0
    return d


def test_onnx_matches_torch(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "policy.onnx"
    assert main(["export", str(run_dir), "-o", str(out)]) == 0
    policy, info = load_policy(run_dir)
    # The normaliser has real statistics after training (not the identity), so baking it in is tested.
    assert float(policy.obs_norm.count) > 0
    assert not torch.allclose(policy.obs_norm.mean, torch.zeros_like(policy.obs_norm.mean))
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["obs"]
    meta = sess.get_modelmeta().custom_metadata_map
    assert meta["env"] == "toy-style" and int(meta["obs_dim"]) == info["obs_dim"]
    rng = np.random.default_rng(0)
    for batch in (1, 7, 256):  # dynamic batch axis
        mean = policy.obs_norm.mean.numpy()
        std = np.sqrt(policy.obs_norm.var.numpy())
        obs = (mean + std * 3.0 * rng.standard_normal((batch, info["obs_dim"]))).astype(np.float32)
        (onnx_action,) = sess.run(None, {"obs": obs})
        with torch.no_grad():
            torch_action = policy.act(torch.from_numpy(obs), deterministic=True)[0].numpy()
        assert onnx_action.shape == (batch, info["action_dim"])
        np.testing.assert_allclose(onnx_action, torch_action, rtol=0, atol=1e-5)
    # Far outside the data, the normaliser's clamp is part of the graph too.
    far = np.full((2, info["obs_dim"]), 1e4, dtype=np.float32)
    with torch.no_grad():
        np.testing.assert_allclose(
            sess.run(None, {"obs": far})[0], policy.act(torch.from_numpy(far), deterministic=True)[0].numpy(), atol=1e-5
        )


def test_export_errors(tmp_path: Path, run_dir: Path) -> None:
    with pytest.raises(ConfigError, match="no checkpoint"):
        export_onnx(tmp_path / "missing", tmp_path / "p.onnx")
    with pytest.raises(ConfigError, match=".onnx"):
        export_onnx(run_dir, tmp_path / "p.txt")
