"""One trainer per run directory: a lock file holding its owner's pid and host.

A second trainer on the same directory refuses with a message naming the owner. The lock is an
``flock`` held on the open file for the trainer's life, so the kernel drops it when the trainer dies
however it dies (a kill, a crash): a lock file left behind is stale and is taken over, and of two
trainers starting at the same moment exactly one gets it. The file's pid and host name the owner in
messages; a file naming a live process on this host, or another host (a directory on a shared disk,
where ``flock`` may not reach), is refused too.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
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


def _owner(text: str) -> dict[str, object]:
    """The owner a lock file's ``text`` names (``{}`` if damaged or empty: stale)."""
    try:
        data = json.loads(text)
    except ValueError:
        return {}
    return data if isinstance(data, dict) else {}


class RunLock:
    """``with RunLock(run_dir): ...`` holds ``run_dir/train.lock`` for this process."""

    def __init__(self, run_dir: str | Path) -> None:
        """A lock on ``run_dir`` (not taken until :meth:`acquire` or ``with``)."""
        self.path = Path(run_dir) / LOCK_NAME
        self.owner = {"pid": os.getpid(), "host": socket.gethostname()}
        self.fd: int | None = None

    def _refuse(self, held: dict[str, object]) -> ConfigError:
        pid, host = held.get("pid", "?"), held.get("host", "?")
        if host not in ("?", self.owner["host"]):
            return ConfigError(f"{self.path.parent}: locked by pid {pid} on host {host}; a trainer on another "
                               f"machine may be using this directory (delete {self.path} if it is not)")  # fmt: skip
        return ConfigError(f"{self.path.parent}: another trainer (pid {pid} on {host}) is training in this run "
                           f"directory; stop it or pass another --run-dir (if no process {pid} runs, delete "
                           f"{self.path})")  # fmt: skip

    def acquire(self) -> None:
        """Take the lock; ConfigError if a live trainer holds it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise self._refuse(_owner(self.path.read_text(errors="replace"))) from None
            try:
                same = os.fstat(fd).st_ino == self.path.stat().st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # released and removed (or replaced) by its owner since we opened it: again
        held = _owner(os.pread(fd, 1 << 16, 0).decode(errors="replace"))
        pid, host = held.get("pid"), held.get("host")
        live_here = isinstance(pid, int) and host == self.owner["host"] and pid != os.getpid() and _alive(pid)
        if live_here or (isinstance(pid, int) and host not in (None, self.owner["host"])):
            os.close(fd)
            raise self._refuse(held)
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(self.owner).encode(), 0)
        self.fd = fd

    def release(self) -> None:
        """Drop the lock if this process holds it (the file goes first, then the flock)."""
        if self.fd is None:
            return
        self.path.unlink(missing_ok=True)
        os.close(self.fd)
        self.fd = None

    def __enter__(self) -> RunLock:
        self.acquire()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.release()
