"""A run directory is safe: one trainer at a time, stale locks taken over, bad checkpoints named clearly."""

import json
import shutil
import socket
import subprocess
import sys

import pytest
import torch

from ampkit.errors import ConfigError
from ampkit.train.checkpoint import CHECKPOINT_NAME, CONFIG_NAME, load_checkpoint
from ampkit.train.recipes import make_config
from ampkit.train.run_lock import LOCK_NAME, RunLock
from ampkit.train.trainer import Trainer

TINY = {"num_envs": 8, "rollout_steps": 8, "keep_checkpoints": 0}


def test_a_second_trainer_refuses_a_locked_directory_and_changes_nothing(tmp_path):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        lock = tmp_path / LOCK_NAME
        tmp_path.mkdir(exist_ok=True)
        lock.write_text(json.dumps({"pid": sleeper.pid, "host": socket.gethostname()}))
        (tmp_path / CONFIG_NAME).write_text("the first run's config\n")
        t = Trainer(make_config("toy-style", steps=64, **TINY), tmp_path)
        with pytest.raises(ConfigError, match=rf"another trainer \(pid {sleeper.pid} on .*\) is training"):
            t.train(progress=False)
        assert (tmp_path / CONFIG_NAME).read_text() == "the first run's config\n"  # nothing was overwritten
        assert json.loads(lock.read_text())["pid"] == sleeper.pid
    finally:
        sleeper.kill()
        sleeper.wait()


def test_a_stale_lock_of_a_dead_process_is_taken_over_and_released_at_the_end(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname()}))
    t = Trainer(make_config("toy-style", steps=64, **TINY), tmp_path)
    t.train(progress=False)
    assert not (tmp_path / LOCK_NAME).exists() and (tmp_path / CHECKPOINT_NAME).is_file()
    (tmp_path / LOCK_NAME).write_text("{not json")  # a damaged lock is stale too
    with RunLock(tmp_path) as held:
        assert json.loads((tmp_path / LOCK_NAME).read_text()) == held.owner
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_lock_held_before_its_owner_is_written_is_not_taken_for_stale(tmp_path):
    # the moment between a trainer creating the lock and writing its pid: the file is empty. It read as
    # damaged, hence stale, and a second trainer took it over while the first went on.
    holder = subprocess.Popen([sys.executable, "-c", (
        "import fcntl, os, sys, time\n"
        f"fd = os.open({str(tmp_path / LOCK_NAME)!r}, os.O_CREAT | os.O_RDWR)\n"
        "fcntl.flock(fd, fcntl.LOCK_EX)\n"
        "print('held', flush=True)\n"
        "time.sleep(60)\n")], stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline() == "held\n"
        assert (tmp_path / LOCK_NAME).read_text() == ""
        with pytest.raises(ConfigError, match="another trainer .* is training in this run directory"):
            RunLock(tmp_path).acquire()
    finally:
        holder.kill()
        holder.wait()
    with RunLock(tmp_path) as held:  # its holder gone, the kernel dropped the flock: the file is stale
        assert json.loads((tmp_path / LOCK_NAME).read_text()) == held.owner


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    Trainer(make_config("toy-style", steps=64, **TINY), d).train(progress=False)
    return d


@pytest.mark.parametrize(
    "damage,message",
    [
        (lambda p: p.write_bytes(b""), "empty \\(0 bytes\\)"),
        (lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]), "not a readable ampkit checkpoint"),
        (lambda p: p.write_bytes(b"hello, not a checkpoint"), "not a readable ampkit checkpoint"),
        (lambda p: torch.save({"weights": torch.zeros(2)}, p), "not an ampkit checkpoint"),
    ],
    ids=["zero-bytes", "truncated", "text", "foreign-torch-file"],
)
def test_a_damaged_checkpoint_is_a_clear_error(run, tmp_path, damage, message):
    d = tmp_path / "copy"
    shutil.copytree(run, d)
    damage(d / CHECKPOINT_NAME)
    with pytest.raises(ConfigError, match=message) as e:
        load_checkpoint(d)
    assert str(d / CHECKPOINT_NAME) in str(e.value) and type(e.value) is ConfigError


def test_a_checkpoint_from_another_environment_is_refused_by_resume(run, tmp_path):
    d = tmp_path / "copy"
    shutil.copytree(run, d)
    _, state = load_checkpoint(d)
    state["dims"] = torch.tensor([99, 2, 8])
    torch.save(state, d / CHECKPOINT_NAME)  # no embedded config: config.json is read
    with pytest.raises(ConfigError, match=r"sizes \[99, 2, 8\] do not fit environment 'toy-style'"):
        Trainer.resume(d)
    state["dims"] = load_checkpoint(run)[1]["dims"]
    del state["policy_opt"]  # hand-edited: a part missing
    torch.save(state, d / CHECKPOINT_NAME)
    with pytest.raises(ConfigError, match="does not fit this version of ampkit's trainer \\(KeyError"):
        Trainer.resume(d)


def test_sigterm_checkpoints_like_ctrl_c_and_the_run_resumes_exactly(tmp_path):
    """Preemption (SIGTERM) mid-run: the iteration finishes, a checkpoint is written, and resuming
    reaches the same weights as a run that was never stopped."""
    import os
    import signal

    cfg = make_config("toy-style", steps=64 * 6, **TINY)  # 6 iterations of 8 envs x 8 steps
    straight = Trainer(cfg, tmp_path / "straight")
    straight.train(progress=False)
    t = Trainer(cfg, tmp_path / "stopped")
    real = t.iterate

    def iterate():
        out = real()
        if t.iteration == 2:
            os.kill(os.getpid(), signal.SIGTERM)
        return out

    t.iterate = iterate  # type: ignore[method-assign]
    t.train(progress=False)
    assert t.iteration == 2 and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    _, state = load_checkpoint(tmp_path / "stopped")
    assert int(state["iteration"]) == 2
    resumed = Trainer.resume(tmp_path / "stopped")
    resumed.train(progress=False)
    for a, b in zip(resumed.policy.parameters(), straight.policy.parameters(), strict=True):
        assert torch.equal(a, b)
