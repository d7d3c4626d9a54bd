"""One writer per directory: the lock that ``train()`` and ``tse bench`` both take.

:func:`hold_lock` is ``fcntl.flock(LOCK_EX | LOCK_NB)`` on a lock file (``.lock``) holding
the holder's pid. A second process is refused at once with :class:`RunLocked`, whose message
names the holder's pid. The kernel releases the lock when its holder dies, even by SIGKILL:
the lock file of a dead holder (a *stale* lock, its pid still written in it) is simply taken
over by the next process. The holder removes the file when it lets go (so a finished or a
refused run leaves no ``.lock`` behind); a taker checks, after locking, that the file it
locked is still the one at that path (else it retries), so the removal cannot let two
processes in at once.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["LOCK_NAME", "RunLocked", "hold_lock", "lock_holder"]

#: The lock file's name inside the directory it guards.
LOCK_NAME = ".lock"


class RunLocked(RuntimeError):
    """Another process holds this directory's lock (its pid is in the message and ``pid``)."""

    def __init__(self, message: str, pid: int | None = None) -> None:
        super().__init__(message)
        self.pid = pid


def lock_holder(path: str | os.PathLike) -> int | None:
    """The pid written in the lock file ``path`` (None when missing or unreadable). The
    process may be dead: only a failed :func:`hold_lock` says the lock is held."""
    try:
        text = Path(path).read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None
    return int(text) if text.isdigit() else None


@contextlib.contextmanager
def hold_lock(path: str | os.PathLike, what: str) -> Iterator[None]:
    """Hold the lock file ``path`` for the ``with`` block; :class:`RunLocked` (naming
    ``what`` and the holder's pid) at once when another process holds it. The directory of
    ``path`` must exist."""
    path = Path(path)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            pid = lock_holder(path)
            holder = f"process {pid}" if pid is not None else "another process"
            raise RunLocked(f"{what} is locked by {holder} (one writer at a time; lock file "
                            f"{path})", pid) from None
        except BaseException:
            os.close(fd)
            raise
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed the file as we opened it: lock the new one
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
