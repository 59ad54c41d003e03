"""Checkpoints: written atomically (temporary file, then ``os.replace``) with the config beside them."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from ampkit.errors import ConfigError
from ampkit.train.config import TrainConfig, load_config, save_config

CHECKPOINT_NAME = "checkpoint.pt"
CONFIG_NAME = "config.json"


def _atomic_write(path: Path, write: Any) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    os.chmod(tmp, 0o644)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def save_checkpoint(run_dir: str | Path, cfg: TrainConfig, state: dict[str, Any]) -> Path:
    """Write ``state`` (tensors, state dicts, numbers) to ``run_dir/checkpoint.pt`` and the config beside it."""
    d = Path(run_dir)
    d.mkdir(parents=True, exist_ok=True)
    _atomic_write(d / CONFIG_NAME, lambda p: save_config(cfg, p))
    path = d / CHECKPOINT_NAME
    _atomic_write(path, lambda p: torch.save(state, p))
    return path


def load_checkpoint(run_dir: str | Path) -> tuple[TrainConfig, dict[str, Any]]:
    """Read a run directory's config and checkpoint (``weights_only=True``: nothing is unpickled blindly)."""
    d = Path(run_dir)
    path = d / CHECKPOINT_NAME
    if not path.is_file():
        raise ConfigError(f"{path}: no checkpoint; pass a run directory written by `ampkit train --run-dir`")
    cfg = load_config(d / CONFIG_NAME)
    state = torch.load(path, map_location="cpu", weights_only=True)
    return cfg, state
