"""Atomic file writes: a temporary file in the same directory, fsynced, renamed over the target.

A crash at any moment leaves either the old file or the new one, whole; a failed write (a full disk, a
file-size limit) leaves the old one, removes the partial new one and raises :class:`RunWriteError`, a
:class:`~ampkit.errors.ConfigError` that names the file and the cause, so that the command line reports
it as one line. Checkpoints, configs, training logs, clips and models all go through :func:`atomic_write`.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path
from typing import Any

from ampkit.errors import ConfigError

#: what a training run says to do once space is freed
RESUME_FIX = "continue the run with `ampkit train --resume`"


def _read_umask() -> int:
    """The process's file-creation mask (read by setting it and putting it back)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: read once at import: setting and restoring it on every write would race with files other threads create
_UMASK = _read_umask()


def fsync_path(path: str | Path) -> None:
    """Flush a file's (or a directory's entries') data to the disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class RunWriteError(ConfigError):
    """A run file could not be written (a full disk, a file-size limit, ...); the message names the file and why.

    A ConfigError, so that the command line reports it as one line (``ampkit train: error: ...``).
    """


_FULL = {
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is used up",
    errno.EFBIG: "the file-size limit was hit (ulimit -f, RLIMIT_FSIZE)",
}


def os_errno(e: BaseException) -> int | None:
    """The errno of the OSError behind ``e`` (torch.save wraps a failed write in a RuntimeError)."""
    seen: BaseException | None = e
    for _ in range(8):
        if seen is None:
            return None
        if isinstance(seen, OSError) and seen.errno is not None:
            return seen.errno
        seen = seen.__cause__ or seen.__context__
    return None


def write_failure(path: Path, num: int, action: str, kept: str, then: str = RESUME_FIX) -> str:
    """The message of a failed write: ``{path}: could not {action} ({code}: {strerror}): {why}; {kept}; {fix}``.

    ``why`` and the fix (free space, then ``then``) are given for a full disk, a used-up quota and a
    file-size limit.
    """
    code = errno.errorcode.get(num, str(num))
    why = _FULL.get(num, "")
    msg = f"{path}: could not {action} ({code}: {os.strerror(num)})" + (f": {why}" if why else "") + f"; {kept}"
    if why:
        msg += f"; free some space (or raise the limit), then {then}"
    return msg


def atomic_write(path: Path, write: Any, then: str = RESUME_FIX, mode: int = 0o644, suffix: str = ".tmp") -> None:
    """Write through a temporary file in the same directory: fsync it, rename it over ``path``, fsync the directory.

    A crash at any moment leaves either the old file or the new one, whole, at ``path``. A failed
    write (a full disk, a file-size limit) removes the temporary file, leaves ``path`` as it was and
    raises :class:`RunWriteError` naming ``path`` and the cause, with ``then`` as what to do after freeing
    space. ``write(tmp)`` writes the temporary file by its name (ending in ``suffix``: a writer that picks the
    format by the extension needs it there); it ends with ``mode`` (umask aside).
    """
    tmp: str | None = None
    replaced = False
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
        os.close(fd)
        os.chmod(tmp, mode & ~_UMASK)
        write(tmp)
        fsync_path(tmp)
        os.replace(tmp, path)
        replaced = True
        fsync_path(path.parent)
    except (OSError, RuntimeError) as e:
        num = os_errno(e)
        if num is None:
            raise
        if replaced:
            kept = f"{path} was written, but its directory could not be synced"
        elif path.exists():
            kept = f"the previous {path.name} is intact, and the partial new one was removed"
        else:
            kept = "the partial file was removed"
        msg = write_failure(path, num, "write it", kept, then)
        raise RunWriteError(msg) from e
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.remove(tmp)
