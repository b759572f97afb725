"""Advisory write locks (flock on a lock file): one writer per folder, readers can tell it is held.

The session store and the benchmark's results folder both use them; the lock dies with its
process, so a killed writer never leaves a folder locked.

A lock file can arrive inside someone else's folder (``.lock -> ~/.bashrc``), so it is opened
with O_NOFOLLOW, must be a regular file, and is never written: nothing of it is truncated or
overwritten. Who holds a lock is read from the kernel's lock table (/proc/locks).
"""

from __future__ import annotations

import errno
import fcntl
import os
import stat
from pathlib import Path

from ovgrasp_studio.errors import InvalidInputError

# O_NONBLOCK: a FIFO planted as the lock file must not hang open()
_FLAGS = os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC


class UnsafeLockError(InvalidInputError):
    """The lock file is a symbolic link, a folder, a FIFO or anything but a regular file."""


def _unsafe(lock_file: Path, what: str) -> UnsafeLockError:
    return UnsafeLockError(
        f"lock file {lock_file} is {what}; refusing to use it",
        hint=f"a lock file is an empty regular file: delete {lock_file} (it holds nothing) and retry",
    )


def _open(lock_file: Path, flags: int) -> int:
    try:
        fd = os.open(lock_file, flags | _FLAGS, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _unsafe(lock_file, "a symbolic link") from None
        if exc.errno == errno.EISDIR:
            raise _unsafe(lock_file, "a folder") from None
        raise InvalidInputError(f"cannot open lock file {lock_file}: {exc.strerror}",
                                hint="check the folder's permissions") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise _unsafe(lock_file, "not a regular file")
    return fd


def acquire(lock_file: Path) -> int | None:
    """The open descriptor holding an exclusive lock on ``lock_file`` (created empty if missing),
    or None when another process holds it. Closing the descriptor releases the lock."""
    fd = _open(Path(lock_file), os.O_RDONLY | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


def held(lock_file: Path) -> bool:
    """Whether some process holds ``lock_file`` exclusively (a missing or unsafe file is not held:
    no lock of ours ever lives on one)."""
    try:
        fd = _open(Path(lock_file), os.O_RDONLY)
    except (UnsafeLockError, InvalidInputError):
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def holder(lock_file: Path) -> int | None:
    """The pid holding a flock on ``lock_file``, from /proc/locks (None where unknown)."""
    try:
        st = os.lstat(lock_file)
        table = Path("/proc/locks").read_text()
    except OSError:
        return None
    key = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    for line in table.splitlines():
        words = line.split()
        # "1: FLOCK  ADVISORY  WRITE 1234 08:01:5678 0 EOF"
        if len(words) >= 6 and words[1] == "FLOCK" and words[5] == key and words[4].isdigit():
            return int(words[4])
    return None
