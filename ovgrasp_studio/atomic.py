"""Atomic file writes: temp file in the same folder, fsync, rename, fsync the folder.

A reader sees the old file or the new one, never half of one, even if the writer is
killed mid-write. Temp files are named by ``temp_path`` only: ``.<name>.tmp-<host>-<pid>-<rand>``,
so a sweep can prove one stale (its writer on this host is dead) and never touches a file it
did not make (a user's ``.scan.tmp-01.ply``, a live ``record``'s temp file).

``root``: the folder the write must stay inside (a session store); no component below it may
be a symbolic link (safepath.inside), and missing folders are created as real ones.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import secrets
import shutil
import socket
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np

from ovgrasp_studio.safepath import inside

_HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]
_TEMP = re.compile(r"^\..+\.tmp-(?P<host>[0-9a-f]{8})-(?P<pid>[0-9]+)-[0-9a-f]{8}$")


def temp_path(path: str | os.PathLike) -> Path:
    """The temp file name beside ``path``: it carries this host and pid (see is_stale_temp)."""
    path = Path(path)
    return path.with_name(f".{path.name}.tmp-{_HOST}-{os.getpid()}-{secrets.token_hex(4)}")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):   # another user's live process, or no pid at all: not provably dead
        return True
    return True


def is_stale_temp(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a temp file temp_path made whose writer (on this host) is dead."""
    match = _TEMP.match(Path(path).name)
    return bool(match) and match["host"] == _HOST and not _pid_alive(int(match["pid"]))


def sweep_stale_temps(folder: str | os.PathLike) -> list[Path]:
    """Remove the stale temp files under ``folder`` (links are not followed); returns them."""
    removed = []
    for here, dirs, files in os.walk(folder):
        for name in files:
            path = Path(here) / name
            if is_stale_temp(path):
                path.unlink(missing_ok=True)
                removed.append(path)
    return removed


def _prepare(path: Path, root) -> None:
    if root is not None:
        inside(root, path, create_dirs=True)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)


def create_temp(path: str | os.PathLike, root=None) -> Path:
    """Create (empty, exclusively, never through a link) the temp file for ``path``; for writers
    that need a file name rather than a file object (Rerun, SQLite). Finish with ``commit``."""
    path = Path(path)
    _prepare(path, root)
    tmp = temp_path(path)
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666))
    return tmp


def fsync_dir(folder: str | os.PathLike) -> None:
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def commit(tmp: str | os.PathLike, path: str | os.PathLike) -> None:
    """Make a finished temp file durable and put it in place (the rename replaces a link at
    ``path``, it never writes through one)."""
    fd = os.open(tmp, os.O_RDONLY | os.O_NOFOLLOW)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    fsync_dir(Path(path).parent)


@contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", *, root=None) -> Iterator[io.IOBase]:
    path = Path(path)
    _prepare(path, root)
    tmp = temp_path(path)
    # 0o666 less the umask (what open() would give); O_NOFOLLOW | O_EXCL: never an existing file
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        fsync_dir(path.parent)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes(path: str | os.PathLike, data: bytes, *, root=None) -> None:
    with atomic_open(path, "wb", root=root) as f:
        f.write(data)


def write_text(path: str | os.PathLike, text: str, *, root=None) -> None:
    write_bytes(path, text.encode("utf-8"), root=root)


def write_json(path: str | os.PathLike, obj, *, root=None) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n", root=root)


def copy_file(src: str | os.PathLike, path: str | os.PathLike, *, root=None) -> None:
    """Copy ``src`` to ``path`` atomically: a killed copy leaves no part-file under the real name."""
    with open(src, "rb") as source, atomic_open(path, "wb", root=root) as f:
        shutil.copyfileobj(source, f, 1 << 20)


def save_npy(path: str | os.PathLike, array: np.ndarray, *, root=None) -> None:
    with atomic_open(path, "wb", root=root) as f:
        np.save(f, np.asarray(array), allow_pickle=False)


def save_npz(path: str | os.PathLike, *, root=None, **arrays: np.ndarray) -> None:
    with atomic_open(path, "wb", root=root) as f:
        np.savez_compressed(f, **{k: np.asarray(v) for k, v in arrays.items()})


def load_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Load every array of an .npz eagerly, never unpickling. A damaged archive is a
    zipfile.BadZipFile, whichever layer noticed (zlib, zipfile, struct)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile):   # refused pickles are ValueErrors
        raise
    except Exception as exc:        # zlib, struct, a member's header that does not parse, ...
        raise zipfile.BadZipFile(f"damaged archive ({type(exc).__name__}: {exc})") from None


def load_npy(path: str | os.PathLike) -> np.ndarray:
    """Load an .npy, never unpickling; anything wrong with the file is a ValueError."""
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError):
        raise
    except Exception as exc:        # numpy parses the header with ast: SyntaxError, TokenError, MemoryError
        raise ValueError(f"unreadable .npy header or data ({type(exc).__name__}: {exc})") from None
