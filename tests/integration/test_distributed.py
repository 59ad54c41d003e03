"""Several trainer processes on torch.distributed with gloo on CPU (issue 19).

The maths: an update on 2 ranks equals one process's update on the concatenated batch, and
normaliser merges are exact. The runs: ``ampkit train`` under torchrun with 2 ranks resumes
exactly, and a rank that dies ends the run with an error naming it and a loadable checkpoint.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from ampkit.nn import RunningNormalizer, guarded_step
from ampkit.rl.config import PPOConfig
from ampkit.rl.policy import ActorCritic
from ampkit.rl.ppo import ppo_update
from ampkit.rl.storage import RolloutStorage
from ampkit.train.distributed import TorchSync, backend_for, rank_seed, shutdown

pytestmark = pytest.mark.skipif(not dist.is_available() or not dist.is_gloo_available(), reason="needs gloo")

HP = PPOConfig(epochs=3, minibatches=1, actor_hidden=(16,), critic_hidden=(16,), target_kl=0.01, learning_rate=3e-3)
T, N, OBS, ACT = 8, 6, 5, 3  # N environments per rank


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _storage(envs: slice) -> RolloutStorage:
    """Rows ``envs`` of one fixed rollout of 2N environments (random but the same in every process)."""
    g = torch.Generator().manual_seed(7)
    full = {k: torch.randn(T, 2 * N, *shape, generator=g) for k, shape in
            (("obs", (OBS,)), ("actions", (ACT,)), ("log_probs", ()), ("values", ()), ("advantages", ()),
             ("returns", ()))}  # fmt: skip
    full["advantages"] = full["advantages"] * 3.0 + 1.0  # not already normalised
    st = RolloutStorage(T, envs.stop - envs.start, OBS, ACT, 1)
    for k, v in full.items():
        setattr(st, k, v[:, envs].clone())
    return st


def _model() -> ActorCritic:
    torch.manual_seed(0)
    return ActorCritic.from_config(HP, OBS, ACT)


def _flat(model: torch.nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for p in model.parameters()])


def _worker(rank: int, port: int, out: str) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    dist.init_process_group("gloo", rank=rank, world_size=2)
    sync = TorchSync(2)
    torch.set_num_threads(1)
    results: dict[str, torch.Tensor] = {}
    # PPO: each rank holds its half of the environments
    model = _model()
    opt = torch.optim.Adam(model.parameters(), lr=HP.learning_rate)
    stats = ppo_update(model, opt, _storage(slice(rank * N, (rank + 1) * N)), HP, torch.Generator(), sync)
    results["ppo"] = _flat(model)
    results["lr"] = torch.tensor(stats["ppo/lr"])
    # normaliser: batches of different sizes per rank, one with a NaN row
    g = torch.Generator().manual_seed(3)
    x = torch.randn(5 + 4 * rank, 4, generator=g, dtype=torch.float64) * (1 + rank) + rank
    if rank == 1:
        x[2, 1] = float("nan")
    norm = RunningNormalizer(4)
    norm.update(torch.randn(7, 4, generator=torch.Generator().manual_seed(9), dtype=torch.float64))  # same on both
    norm.update(x, sync)
    results["norm"] = torch.cat((norm.count.reshape(1), norm.mean, norm.var))
    # a step whose loss is NaN on one rank is skipped on both
    w = torch.nn.Parameter(torch.ones(2))
    sgd = torch.optim.SGD([w], lr=0.5)
    loss = (w * (float("nan") if rank == 1 else 1.0)).sum()
    results["nan_step_taken"] = torch.tensor(float(guarded_step(sgd, loss, [w], None, sync)))
    results["nan_step_w"] = w.detach().clone()
    loss = (w * torch.tensor([1.0, 2.0]) * (rank + 1)).sum()  # gradients (1, 2) and (2, 4): mean (1.5, 3)
    guarded_step(sgd, loss, [w], None, sync)
    results["mean_step_w"] = w.detach().clone()
    shutdown()  # what `ampkit train` does after a finished run
    results["left_group"] = torch.tensor(float(not dist.is_initialized()))
    torch.save(results, f"{out}.{rank}")


@pytest.fixture(scope="module")
def two_ranks(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("dist") / "r")
    mp.spawn(_worker, args=(_free_port(), out), nprocs=2, join=True)
    return [torch.load(f"{out}.{r}") for r in (0, 1)]


def test_ppo_update_on_two_ranks_equals_one_process_on_the_concatenated_batch(two_ranks):
    model = _model()
    opt = torch.optim.Adam(model.parameters(), lr=HP.learning_rate)
    stats = ppo_update(model, opt, _storage(slice(0, 2 * N)), HP, torch.Generator())
    single = _flat(model)
    assert not torch.allclose(single, _flat(_model()), atol=1e-4)  # the update moved the parameters
    for r in (0, 1):
        torch.testing.assert_close(two_ranks[r]["ppo"], single, rtol=0, atol=1e-6)
        assert float(two_ranks[r]["lr"]) == pytest.approx(stats["ppo/lr"])  # the KL-adapted step size too
    assert torch.equal(two_ranks[0]["ppo"], two_ranks[1]["ppo"])  # bit-identical across ranks


def test_normaliser_merge_over_ranks_is_exact(two_ranks):
    g = torch.Generator().manual_seed(3)
    parts = []
    for rank in (0, 1):
        x = torch.randn(5 + 4 * rank, 4, generator=g if rank == 0 else torch.Generator().manual_seed(3),
                        dtype=torch.float64) * (1 + rank) + rank  # fmt: skip
        parts.append(x)
    parts[1] = parts[1][[0, 1, 3, 4, 5, 6, 7, 8]]  # the NaN row is left out
    first = torch.randn(7, 4, generator=torch.Generator().manual_seed(9), dtype=torch.float64)
    allx = torch.cat([first, *parts]).numpy()
    expect = torch.cat((torch.tensor([allx.shape[0]], dtype=torch.float64),
                        torch.from_numpy(allx.mean(0)), torch.from_numpy(allx.var(0))))  # fmt: skip
    for r in (0, 1):
        torch.testing.assert_close(two_ranks[r]["norm"], expect, rtol=1e-12, atol=1e-12)


def test_a_nan_loss_on_one_rank_skips_the_step_on_both_and_gradients_are_averaged(two_ranks):
    for r in (0, 1):
        assert float(two_ranks[r]["nan_step_taken"]) == 0.0
        assert torch.equal(two_ranks[r]["nan_step_w"], torch.ones(2))
        torch.testing.assert_close(two_ranks[r]["mean_step_w"], torch.tensor([1 - 0.75, 1 - 1.5]))


def test_a_finished_rank_leaves_the_process_group(two_ranks):
    # without it gloo's threads outlive the interpreter and a rank can abort (SIGABRT) at exit
    assert [float(two_ranks[r]["left_group"]) for r in (0, 1)] == [1.0, 1.0]
    shutdown()  # no group in this process: nothing to do


def test_rank_seeds_differ_and_backends_follow_the_device():
    seeds = {rank_seed(5, r) for r in range(64)}
    assert len(seeds) == 64 and rank_seed(5, 0) == 5
    assert backend_for("cpu", 2, 0) == "gloo" and backend_for("cuda", 2, 2) == "nccl"
    assert backend_for("cuda", 4, 1) == "gloo"  # several ranks on one GPU: NCCL refuses them
    assert backend_for("cuda:0", 2, 2) == "gloo"  # one index for every rank: both on GPU 0
    assert backend_for("cuda", 8, 8) == "nccl"  # two machines of 8 GPUs: 8 local ranks each, not the world's 16


def test_the_backend_counts_this_machines_ranks(monkeypatch):
    from ampkit.train.distributed import local_world

    monkeypatch.setenv("WORLD_SIZE", "16")
    monkeypatch.setenv("LOCAL_WORLD_SIZE", "8")
    assert local_world() == 8  # two machines of 8: init counted 16 against 8 GPUs and took gloo
    monkeypatch.delenv("LOCAL_WORLD_SIZE")
    assert local_world() == 16


# ----------------------------------------------------------------- runs under torchrun

PER_IT = 16 * 16  # environment steps per rank and iteration
SMALL = ["--set", "num_envs=16", "--set", "rollout_steps=16", "--set", "ppo.epochs=2", "--set", "ppo.minibatches=2"]


def _torchrun(run: Path, steps: int, *extra: str, resume: bool = False) -> subprocess.CompletedProcess:
    where = ["--resume", str(run)] if resume else ["--env", "toy-style", "--run-dir", str(run), "--seed", "3", *SMALL]
    argv = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
            "-m", "ampkit.cli", "train", *where, "--steps", str(steps), "--no-progress", *extra]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(argv, capture_output=True, text=True, timeout=300, env=env)


def _weights(run: Path) -> dict[str, torch.Tensor]:
    from ampkit.train.checkpoint import load_checkpoint

    return load_checkpoint(run)[1]["policy"]


def test_a_two_rank_run_resumes_exactly(tmp_path, monkeypatch):
    from ampkit import cli
    from ampkit.train.checkpoint import load_checkpoint

    whole, parts = tmp_path / "whole", tmp_path / "parts"
    total = 4 * 2 * PER_IT  # 4 iterations of 2 ranks
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    # `ampkit train --nproc 2` starts the same torchrun as _torchrun does
    args = ["train", "--nproc", "2", "--env", "toy-style", "--run-dir", str(whole), "--seed", "3", *SMALL,
            "--steps", str(total), "--no-progress"]  # fmt: skip
    assert cli.main(args) == 0
    r = _torchrun(parts, total // 2)
    assert r.returncode == 0, r.stderr[-3000:]
    r = _torchrun(parts, total, resume=True)
    assert r.returncode == 0, r.stderr[-3000:]
    cfg, state = load_checkpoint(whole)
    assert int(state["iteration"]) == 4 and int(state["steps"]) == total and len(state["ranks"]) == 2
    assert not torch.equal(state["ranks"][0]["obs"], state["ranks"][1]["obs"])  # each rank its own environments
    for k, v in _weights(whole).items():
        assert torch.equal(v, _weights(parts)[k]), k
    lines = (whole / "metrics.jsonl").read_text().splitlines()
    assert len(lines) == 4  # rank 0 alone logs


def _rank_pids(parent: int) -> dict[int, int]:
    """``{rank: pid}`` of the torchrun workers under process ``parent``."""
    out: dict[int, int] = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) != parent:
            continue
        for item in environ:
            if item.startswith(b"RANK="):
                out[int(item[5:])] = int(pid)
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_rank_that_dies_ends_the_run_with_a_clear_error_and_a_loadable_checkpoint(tmp_path):
    from ampkit.train.checkpoint import CHECKPOINT_NAME, load_checkpoint

    run = tmp_path / "run"
    argv = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
            "-m", "ampkit.cli", "train", "--env", "toy-style", "--run-dir", str(run), *SMALL,
            "--set", "checkpoint_every=1", "--steps", str(10**7), "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not (run / CHECKPOINT_NAME).exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert (run / CHECKPOINT_NAME).exists(), "no checkpoint within 2 minutes"
        time.sleep(1.0)
        os.kill(_rank_pids(proc.pid)[1], signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0
    assert "rank      : 1" in err and "Signal 9 (SIGKILL)" in err  # torchrun's report names the dead rank
    cfg, state = load_checkpoint(run)  # the last checkpoint is whole
    assert int(state["iteration"]) >= 1 and len(state["ranks"]) == 2
