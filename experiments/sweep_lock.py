"""One sweep at a time per sweep directory: an advisory lock on ``OUT/sweep.lock``.

The lock is a POSIX record lock on the file (``lockf``: released by the kernel when the holder
exits, however it exits, so a killed sweep never leaves a stale lock); the file holds the
holder's pid so that a refused sweep can name it. A record lock belongs to the process, not to
the open file, so the workers the holder forks (an atlas keeps one pool of workers for all its
cells) do not hold it after the holder releases it, as they would hold an inherited ``flock``.
"""

from __future__ import annotations

import errno
import fcntl
import os
from pathlib import Path

from experiments.sweep_table import SweepError

__all__ = ["LOCK", "SweepLock"]

LOCK = "sweep.lock"


class SweepLock:
    """Hold the lock of sweep directory ``out`` (a context manager); :class:`SweepError`
    naming the holder's pid when another process holds it."""

    def __init__(self, out: Path) -> None:
        self.path = Path(out) / LOCK
        self._fd: int | None = None

    def acquire(self) -> None:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EACCES, errno.EAGAIN):
                os.close(fd)
                raise
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise SweepError(f"{self.path.parent} is in use by another sweep (pid {holder}); "
                             f"wait for it to end, or stop it, then --resume") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            os.close(self._fd)  # closing drops the lock
            self._fd = None

    def __enter__(self) -> "SweepLock":
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
