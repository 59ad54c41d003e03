"""``TrainConfig.device``: the learner on a GPU fed by the CPU simulation (issue 19).

Here (no CUDA) the checks are the configuration's: the names accepted, the error for a missing GPU,
and that every tensor of a CPU run stays where it was. Where CUDA exists, one iteration on the GPU
matches the same iteration on the CPU (the noise is drawn on the CPU in both).
"""

import pytest
import torch

from ampkit.cli import main
from ampkit.errors import ConfigError
from ampkit.train.distributed import learner_device
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

SMALL = {"num_envs": 32, "rollout_steps": 16, "ppo.epochs": 2, "ppo.minibatches": 2}
CUDA = torch.cuda.is_available()


def test_device_names_and_the_missing_gpu_error(capsys):
    assert learner_device("cpu") == torch.device("cpu")
    for bad in ("gpu", "cuda:x", "CUDA", "cuda:"):
        with pytest.raises(ConfigError, match="device"):
            make_config("toy-style", device=bad)
    if not CUDA:
        with pytest.raises(ConfigError, match=r"device='cuda'.*sees no CUDA GPU.*device=cpu"):
            learner_device("cuda")
        assert main(["train", "--env", "toy-style", "--steps", "64", "--device", "cuda", "--no-progress"]) == 2
        assert "sees no CUDA GPU" in capsys.readouterr().err


def test_a_cpu_run_keeps_every_network_on_the_cpu():
    t = Trainer(make_config("toy-style", steps=32 * 16 * 2, seed=1, device="cpu", **SMALL))
    t.train(progress=False)
    assert t.device == torch.device("cpu") and t.policy.device == torch.device("cpu")
    assert t.prior is not None and t.prior.device == torch.device("cpu")


@pytest.mark.skipif(not CUDA, reason="needs a CUDA GPU (the device script runs it: benchmarks/device_run.sh)")
def test_one_iteration_on_the_gpu_matches_the_cpu():
    runs = {}
    for dev in ("cpu", "cuda"):
        t = Trainer(make_config("toy-style", steps=32 * 16 * 3, seed=3, device=dev, **SMALL))
        stats = [t.iterate() for _ in range(3)]
        runs[dev] = (t, stats)
    (cpu, s_cpu), (gpu, s_gpu) = runs["cpu"], runs["cuda"]
    assert gpu.policy.device.type == "cuda" and gpu.prior.device.type == "cuda"
    torch.testing.assert_close(gpu.storage.actions, cpu.storage.actions, rtol=1e-4, atol=1e-4)
    for a, b in zip(cpu.policy.parameters(), gpu.policy.parameters(), strict=True):
        torch.testing.assert_close(b.cpu(), a, rtol=1e-3, atol=1e-4)
    assert abs(s_gpu[-1]["disc/loss"] - s_cpu[-1]["disc/loss"]) < 1e-3
