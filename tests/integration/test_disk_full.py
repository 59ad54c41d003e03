"""Training into a full disk (issue 18, reliability): a clear error naming the file, and the last checkpoint kept.

A full disk is made without root: the trainer's process gets a file-size limit
(``RLIMIT_FSIZE``, as ``ulimit -f``) below a checkpoint's size, with SIGXFSZ ignored, so that
writing the checkpoint fails with EFBIG as a full disk fails with ENOSPC. Where a user namespace
may mount a tmpfs (``unshare -rm``), the slow test fills a real, small filesystem (ENOSPC).
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from ampkit.atomic import RunWriteError
from ampkit.errors import ConfigError
from ampkit.train.checkpoint import CHECKPOINT_NAME, CONFIG_NAME, load_checkpoint, save_checkpoint
from ampkit.train.config import TrainConfig
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE and tmpfs: Linux")

PER_ITERATION = 16 * 16
SMALL = {"num_envs": 16, "rollout_steps": 16, "checkpoint_every": 1, "ppo.epochs": 2, "ppo.minibatches": 2}
LIMIT = 256 * 1024  # bytes: above config.json, run_info.json, a snapshot and the logs; below checkpoint.pt (~540 kB)


def _digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _temporaries(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*.tmp"))


def _file_size_limit(limit: int):
    def apply() -> None:  # in the child, before exec: writes past `limit` bytes fail with EFBIG, not SIGXFSZ
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_a_file_size_limit_mid_run_is_a_clear_error_and_the_last_checkpoint_survives(tmp_path):
    run = tmp_path / "run"
    Trainer(make_config("toy-style", steps=2 * PER_ITERATION, seed=5, **SMALL), run).train(progress=False)
    before = _digest(run / CHECKPOINT_NAME)
    assert (run / CHECKPOINT_NAME).stat().st_size > LIMIT
    # the same run, continued to 4 iterations by `ampkit train --resume` under the limit
    argv = [sys.executable, "-m", "ampkit.cli", "train", "--resume", str(run), "--steps", str(4 * PER_ITERATION),
            "--no-progress"]  # fmt: skip
    out = subprocess.run(argv, capture_output=True, text=True, timeout=300, preexec_fn=_file_size_limit(LIMIT))
    assert out.returncode == 2, out.stderr
    err = out.stderr.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith(f"ampkit train: error: {run / CHECKPOINT_NAME}: could not write it (EFBIG: File too large)")
    assert "the file-size limit was hit" in err and "the previous checkpoint.pt is intact" in err
    # the previous checkpoint is untouched and whole, the partial one is gone, the lock released
    assert _digest(run / CHECKPOINT_NAME) == before
    cfg, state = load_checkpoint(run)
    assert state["iteration"] == 2 and cfg.total_steps == 2 * PER_ITERATION
    assert _temporaries(run) == [] and not (run / "train.lock").exists()
    # with the limit lifted, the run goes on from that checkpoint to the end
    t = Trainer.resume(run, total_steps=4 * PER_ITERATION)
    assert t.iteration == 2
    t.train(progress=False)
    assert load_checkpoint(run)[1]["iteration"] == 4


def test_the_first_checkpoint_failing_leaves_no_partial_file(tmp_path):
    """In this process: the file-size limit lowered around one save_checkpoint, then restored."""
    big = {"policy": {"w": torch.zeros(100_000)}, "iteration": 1, "steps": 1}
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, hard))
        with pytest.raises(RunWriteError, match="checkpoint.pt: could not write it \\(EFBIG") as e:
            save_checkpoint(tmp_path, TrainConfig(), big)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, old)
    assert isinstance(e.value, ConfigError) and "the partial file was removed" in str(e.value)
    assert isinstance(e.value.__cause__, RuntimeError | OSError)
    assert sorted(p.name for p in tmp_path.iterdir()) == [CONFIG_NAME]  # no checkpoint.pt, no temporary
    with pytest.raises(ConfigError, match="no checkpoint"):
        load_checkpoint(tmp_path)


def _can_mount_tmpfs(where: Path) -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", f"mount -t tmpfs -o size=1m tmpfs '{where}'"],
                           capture_output=True, timeout=30)  # fmt: skip
    return probe.returncode == 0


_IN_TMPFS = """
import hashlib, json, os, sys
from pathlib import Path
from ampkit.train.checkpoint import CHECKPOINT_NAME, load_checkpoint
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

run = Path(sys.argv[1]) / "run"
small = json.loads(sys.argv[2])
Trainer(make_config("toy-style", steps=2 * 256, seed=5, **small), run).train(progress=False)
before = hashlib.sha256((run / CHECKPOINT_NAME).read_bytes()).hexdigest()
vfs = os.statvfs(run)
free = vfs.f_bavail * vfs.f_frsize
with open(Path(sys.argv[1]) / "filler", "wb") as f:  # the disk full but for 96 kB: the logs fit, a checkpoint not
    f.write(b"\\0" * (free - 96 * 1024))
t = Trainer.resume(run, total_steps=4 * 256)
try:
    t.train(progress=False)
    error = None
except Exception as e:
    error = f"{type(e).__name__}: {e}"
_, state = load_checkpoint(run)
print(json.dumps({
    "error": error, "iteration": state["iteration"],
    "same": hashlib.sha256((run / CHECKPOINT_NAME).read_bytes()).hexdigest() == before,
    "temporaries": sorted(str(p) for p in run.rglob("*.tmp")), "lock": (run / "train.lock").exists(),
}))
"""


@pytest.mark.slow
def test_a_full_tmpfs_is_a_clear_error_and_the_last_checkpoint_survives(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    if not _can_mount_tmpfs(disk):
        pytest.skip("no tmpfs: `unshare -rm` cannot mount here")
    script = f"mount -t tmpfs -o size=2m tmpfs '{disk}' && exec \"$0\" -c \"$1\" '{disk}' '{json.dumps(SMALL)}'"
    out = subprocess.run(["unshare", "-rm", "sh", "-c", script, sys.executable, textwrap.dedent(_IN_TMPFS)],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    error = res["error"]
    assert error is not None and error.startswith(f"RunWriteError: {disk / 'run' / CHECKPOINT_NAME}: could not write")
    assert "(ENOSPC: No space left on device): the disk is full" in error, error
    assert "the previous checkpoint.pt is intact" in error
    assert res == {"error": error, "iteration": 2, "same": True, "temporaries": [], "lock": False}
    assert not any(disk.iterdir())  # the tmpfs lived only in the namespace


def test_clip_and_model_files_keep_the_old_file_when_a_write_fails(tmp_path, capsys):
    """`sim mjcf --out` once truncated a good file to the limit; clips and models now write atomically."""
    from ampkit.cli import main
    from ampkit.motion.formats.npz import save_npz

    old_xml, old_npz = tmp_path / "a1.xml", tmp_path / "clip.npz"
    old_xml.write_text("<mujoco/>\n")
    save_npz(old_npz, fps=30.0, x=np.zeros(4))
    before = {p: _digest(p) for p in (old_xml, old_npz)}
    assert oct(old_npz.stat().st_mode & 0o777) == oct(0o644 & ~_umask())  # readable as other files are (was 0600)
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        resource.setrlimit(resource.RLIMIT_FSIZE, (8192, hard))
        assert main(["sim", "mjcf", "a1", "--out", str(old_xml)]) == 2
        with pytest.raises(
            RunWriteError, match=r"clip.npz: could not write it \(EFBIG.*the previous clip.npz is intact"
        ):
            save_npz(old_npz, fps=30.0, x=np.zeros(100_000))
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, old)
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and "a1.xml: could not write it (EFBIG" in err and "write it again" in err
    assert {p: _digest(p) for p in (old_xml, old_npz)} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a1.xml", "clip.npz"]  # no temporaries left


def test_a_video_that_cannot_be_written_whole_keeps_the_old_one(tmp_path):
    from ampkit.eval.video import write_video

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (96, 96, 3), dtype=np.uint8) for _ in range(30)]
    for name in ("clip.gif", "clip.mp4"):
        old_file = tmp_path / name
        old_file.write_bytes(b"an earlier render")
        soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
        old = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        try:
            resource.setrlimit(resource.RLIMIT_FSIZE, (4096, hard))  # noise frames compress to far more
            with pytest.raises(RunWriteError, match=rf"{name}: could not write it \(EFBIG.*render it again"):
                write_video(iter(frames), old_file, fps=30, progress=False)
        finally:
            resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
            signal.signal(signal.SIGXFSZ, old)
        assert old_file.read_bytes() == b"an earlier render"  # it was truncated to the limit
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.gif", "clip.mp4"]
    assert write_video(iter(frames), tmp_path / "clip.gif", fps=30, progress=False) == 30  # and with room, it writes


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
