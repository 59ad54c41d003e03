"""Checkpoints: written atomically (temporary file, then ``os.replace``) with the config beside them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import torch

from ampkit.atomic import atomic_write, fsync_path
from ampkit.errors import ConfigError
from ampkit.eval.plots import METRICS_NAME
from ampkit.train.config import TrainConfig, from_dict, load_config, save_config, to_dict

CHECKPOINT_NAME = "checkpoint.pt"
CONFIG_NAME = "config.json"
RUN_INFO_NAME = "run_info.json"
SNAPSHOT_DIR = "checkpoints"


def _torch_save(obj: Any, path: str) -> None:
    """``torch.save`` through a Python file, so that a failed write raises an OSError with its errno.

    (Given a path, torch's own writer reports a full disk only as ``unexpected pos ...``.)
    """
    with open(path, "wb") as f:
        torch.save(obj, f)


def remove_stale_temporaries(run_dir: str | Path) -> list[Path]:
    """Delete the temporary files of writes that never finished (a trainer killed mid-write left them).

    For the trainer that holds the run directory's lock: no other process writes these names there.
    Returns the files removed.
    """
    d = Path(run_dir)
    names = (CHECKPOINT_NAME, CONFIG_NAME, RUN_INFO_NAME, METRICS_NAME)  # (a resume trims the log atomically)
    stale = [p for name in names for p in d.glob(f".{name}.*.tmp")]
    stale += (d / SNAPSHOT_DIR).glob(".step_*.pt.*.tmp")
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def save_checkpoint(run_dir: str | Path, cfg: TrainConfig, state: dict[str, Any]) -> Path:
    """Write ``state`` (tensors, state dicts, numbers) to ``run_dir/checkpoint.pt`` and the config beside it.

    The checkpoint also carries the whole config (train and environment) as JSON under ``"config"``,
    so a checkpoint and the config it was trained with are one file: :func:`load_checkpoint` reads that.
    The training log (``metrics.jsonl``, flushed after each line) is synced to the disk first: after a
    power cut the checkpoint never runs ahead of the lines that a resumed run continues after.
    """
    d = Path(run_dir)
    d.mkdir(parents=True, exist_ok=True)
    if (d / METRICS_NAME).is_file():
        fsync_path(d / METRICS_NAME)
    atomic_write(d / CONFIG_NAME, lambda p: save_config(cfg, p))
    path = d / CHECKPOINT_NAME
    atomic_write(path, lambda p: _torch_save({**state, "config": json.dumps(to_dict(cfg))}, p))
    return path


def load_checkpoint(run_dir: str | Path) -> tuple[TrainConfig, dict[str, Any]]:
    """Read a run directory's config and checkpoint (``weights_only=True``: nothing is unpickled blindly)."""
    d = Path(run_dir)
    path = d / CHECKPOINT_NAME
    if not path.is_file():
        raise ConfigError(f"{path}: no checkpoint; pass a run directory written by `ampkit train --run-dir`")
    snapshots = sorted((d / SNAPSHOT_DIR).glob("step_*.pt"))
    fallback = (f"; the last snapshot, {snapshots[-1]}, holds its policy and discriminator weights "
                "(torch.load(..., weights_only=True)), not the optimiser and environment state a resume needs"
                if snapshots else "")  # fmt: skip
    if path.stat().st_size == 0:
        raise ConfigError(f"{path}: the checkpoint is empty (0 bytes): it was never written whole{fallback}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncated, not a torch file, or holding objects that weights_only refuses
        raise ConfigError(
            f"{path}: not a readable ampkit checkpoint ({type(e).__name__}: {str(e).splitlines()[0][:200]}); "
            f"it is damaged or was written by something else{fallback}"
        ) from None
    if not isinstance(state, dict) or not {"policy", "iteration", "steps"} <= set(state):
        keys = sorted(state)[:8] if isinstance(state, dict) else type(state).__name__
        raise ConfigError(f"{path}: not an ampkit checkpoint (it holds {keys}, not policy/iteration/steps)")
    embedded = state.pop("config", None)
    if isinstance(embedded, str):  # the config the weights were trained with, written with them
        try:
            cfg = from_dict(TrainConfig, json.loads(embedded))
        except (json.JSONDecodeError, TypeError, ValueError) as e:
            raise ConfigError(f"{path}: its embedded config is damaged ({e}); the checkpoint cannot be trusted") from e
    else:  # written before checkpoints carried their config
        cfg = load_config(d / CONFIG_NAME)
    return cfg, state


def check_dims(run_dir: str | Path, state: dict[str, Any], dims: list[int], env: str) -> None:
    """ConfigError unless checkpoint ``state``'s (observation, action, feature) sizes are ``dims`` (if it has them)."""
    if "dims" in state and state["dims"].tolist() != dims:
        raise ConfigError(
            f"{run_dir}: the checkpoint's (observation, action, feature) sizes {state['dims'].tolist()} do not "
            f"fit environment {env!r} built from its config ({dims}); was it copied from another run?"
        )


def load_or_explain(run_dir: str | Path, load: Any, state: dict[str, Any]) -> None:
    """``load(state)``; a checkpoint that does not fit this trainer (a missing key, a wrong shape) is a ConfigError."""
    try:
        load(state)
    except (KeyError, RuntimeError, ValueError) as e:
        raise ConfigError(
            f"{run_dir}: the checkpoint does not fit this version of ampkit's trainer ({type(e).__name__}: "
            f"{str(e).splitlines()[0][:200]}); evaluate it with the version that wrote it, or start a new run"
        ) from None


def save_snapshot(run_dir: str | Path, state: dict[str, Any], steps: int, keep: int) -> Path:
    """Write ``run_dir/checkpoints/step_<steps>.pt`` atomically and delete all but the newest ``keep``.

    Snapshots of later steps than ``steps`` are deleted first: they belong to a run that does not go on
    (an earlier run in this directory, or steps after the checkpoint that a resumed run repeats), and
    would otherwise outrank this run's own by name.
    """
    d = Path(run_dir) / SNAPSHOT_DIR
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"step_{steps:012d}.pt"
    for later in sorted(d.glob("step_*.pt")):
        if later.name > path.name:
            later.unlink()
    atomic_write(path, lambda p: _torch_save(state, p))
    for old in sorted(d.glob("step_*.pt"))[:-keep]:
        old.unlink()
    return path


def git_revision(cwd: str | Path | None = None) -> dict[str, Any]:
    """``{"commit": sha or None, "dirty": bool or None}`` of the git checkout holding this package (or ``cwd``)."""
    where = Path(cwd) if cwd is not None else Path(__file__).resolve().parent

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=where, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    sha = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no") if sha else None
    return {"commit": sha, "dirty": bool(status) if status is not None else None}


def write_run_info(run_dir: str | Path, cfg: TrainConfig, step: int = 0) -> Path:
    """Write the resolved config and ``run_info.json`` (git revision, command line, versions) into ``run_dir``.

    A run resumed at ``step`` > 0 keeps the first start's record and adds this start's under ``"resumed"``
    (``[{"step", "git", "argv", ...}]``, oldest first); ``"config"`` is always the latest.
    """
    import mujoco

    d = Path(run_dir)
    d.mkdir(parents=True, exist_ok=True)
    atomic_write(d / CONFIG_NAME, lambda p: save_config(cfg, p))
    info: dict[str, Any] = {
        "git": git_revision(),
        "argv": sys.argv,
        "python": sys.version.split()[0],
        "torch": torch.__version__,
        "mujoco": mujoco.__version__,
    }
    path = d / RUN_INFO_NAME
    first = _read_json(path) if step > 0 else None
    if first is not None:
        first["resumed"] = [*first.get("resumed", []), {"step": step, **info}]
        info = first
    info["config"] = to_dict(cfg)
    atomic_write(path, lambda p: Path(p).write_text(json.dumps(info, indent=2) + "\n"))
    return path


def _read_json(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path``, or None where it is missing or unreadable."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None
