"""Advisory write locks (flock on a lock file): one writer per folder, readers can tell it is held.

The session store and the benchmark's results folder both use them; the lock dies with its
process, so a killed writer never leaves a folder locked.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path


def acquire(lock_file: Path) -> int | None:
    """The open descriptor holding an exclusive lock on ``lock_file`` (created if missing),
    or None when another process holds it. Closing the descriptor releases the lock."""
    fd = os.open(lock_file, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


def held(lock_file: Path) -> bool:
    """Whether some process holds ``lock_file`` exclusively (a missing file is not held)."""
    if not lock_file.exists():
        return False
    fd = os.open(lock_file, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)
