"""Checkpoint files are fsynced before the rename and their directory after it."""

import os

import torch

import ampkit.train.checkpoint as ckpt
from ampkit.train.config import TrainConfig


def test_each_file_is_fsynced_then_renamed_then_its_directory_fsynced(tmp_path, monkeypatch):
    events: list[tuple[str, str]] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        return real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", str(dst)))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    ckpt.save_checkpoint(tmp_path, TrainConfig(), {"policy": {}, "iteration": 0, "steps": 0, "x": torch.ones(3)})
    d = str(tmp_path)
    kinds = [(k, "dir" if p == d else ("tmp" if os.path.basename(p).startswith(".") else p)) for k, p in events]
    cfg, ck = str(tmp_path / ckpt.CONFIG_NAME), str(tmp_path / ckpt.CHECKPOINT_NAME)
    assert kinds == [("fsync", "tmp"), ("replace", cfg), ("fsync", "dir"),
                     ("fsync", "tmp"), ("replace", ck), ("fsync", "dir")]  # fmt: skip
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]
    cfg_back, state = ckpt.load_checkpoint(tmp_path)
    assert cfg_back == TrainConfig() and torch.equal(state["x"], torch.ones(3))


def test_the_training_log_is_synced_before_the_checkpoint(tmp_path, monkeypatch):
    """Flushed lines sit in the page cache; a power cut after the checkpoint's rename would lose them, and the
    resumed run (which keeps the lines up to the checkpoint's step) would have a gap in its curve."""
    log = tmp_path / ckpt.METRICS_NAME
    log.write_text('{"step": 16}\n')
    events: list[str] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append("fsync " + os.path.basename(os.readlink(f"/proc/self/fd/{fd}")))
        return real_fsync(fd)

    def replace(src, dst):
        events.append("replace " + os.path.basename(dst))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    ckpt.save_checkpoint(tmp_path, TrainConfig(), {"policy": {}, "iteration": 0, "steps": 16})
    assert events[0] == "fsync " + ckpt.METRICS_NAME
    assert events.index("replace " + ckpt.CHECKPOINT_NAME) > 0


def test_stale_temporaries_of_every_atomic_write_are_removed(tmp_path):
    """A kill mid-write leaves ``.NAME.XXXX.tmp``: the checkpoint, config, run info, snapshots, and the training
    log that a resume trims (once left behind by a kill during that trim); other files stay."""
    snaps = tmp_path / ckpt.SNAPSHOT_DIR
    snaps.mkdir()
    stale = [tmp_path / f".{n}.ab12.tmp" for n in ("checkpoint.pt", "config.json", "run_info.json", "metrics.jsonl")]
    stale.append(snaps / ".step_000000004096.pt.cd34.tmp")
    kept = [tmp_path / "metrics.jsonl", tmp_path / ".notes.txt.ab12.tmp", snaps / "step_000000004096.pt"]
    for p in stale + kept:
        p.write_text("x")
    assert sorted(ckpt.remove_stale_temporaries(tmp_path)) == sorted(stale)
    assert [p.exists() for p in stale] == [False] * 5 and all(p.exists() for p in kept)
