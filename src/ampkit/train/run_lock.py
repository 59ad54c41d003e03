"""One trainer per run directory: a lock file holding its owner's pid and host.

A second trainer on the same directory refuses with a message naming the owner. A lock left by
a killed run (its pid no longer runs on this host) is stale and is taken over. Taking over is
atomic: the new lock is written to a temporary file and renamed over the old one, then read back.
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
from pathlib import Path
from types import TracebackType

from ampkit.errors import ConfigError

LOCK_NAME = "train.lock"


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this machine."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, under another user
        return True
    return True


class RunLock:
    """``with RunLock(run_dir): ...`` holds ``run_dir/train.lock`` for this process."""

    def __init__(self, run_dir: str | Path) -> None:
        """A lock on ``run_dir`` (not taken until :meth:`acquire` or ``with``)."""
        self.path = Path(run_dir) / LOCK_NAME
        self.owner = {"pid": os.getpid(), "host": socket.gethostname()}

    def _read(self) -> dict[str, object] | None:
        try:
            data = json.loads(self.path.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return {}  # damaged: treated as stale
        return data if isinstance(data, dict) else {}

    def acquire(self) -> None:
        """Take the lock; ConfigError if a live trainer holds it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(self.owner)
        try:
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            held = self._read()
            if held is not None:
                pid, host = held.get("pid"), held.get("host")
                if isinstance(pid, int) and host == self.owner["host"] and pid != os.getpid() and _alive(pid):
                    raise ConfigError(
                        f"{self.path.parent}: another trainer (pid {pid} on {host}) is training in this run "
                        f"directory; stop it or pass another --run-dir (if no process {pid} runs, delete {self.path})"
                    ) from None
                if isinstance(pid, int) and host not in (None, self.owner["host"]):
                    raise ConfigError(
                        f"{self.path.parent}: locked by pid {pid} on host {host}; a trainer on another machine "
                        f"may be using this directory (delete {self.path} if it is not)"
                    ) from None
            fd_tmp, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{LOCK_NAME}.", suffix=".tmp")
            with os.fdopen(fd_tmp, "w") as f:
                f.write(text)
            os.replace(tmp, self.path)  # take over the stale lock
            if self._read() != self.owner:
                msg = f"{self.path}: another trainer took this run directory's lock at the same moment"
                raise ConfigError(msg) from None
            return
        with os.fdopen(fd, "w") as f:
            f.write(text)

    def release(self) -> None:
        """Drop the lock if this process holds it."""
        if self._read() == self.owner:
            self.path.unlink(missing_ok=True)

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.release()
