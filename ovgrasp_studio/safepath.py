"""Paths inside a folder that may have come from someone else (a session folder, a results folder).

A planted symbolic link (``stages -> ~``, ``session.json -> ~/.bashrc``) would send our reads
and writes outside that folder, so every component between the trusted root and the file is
checked with lstat: a link anywhere below the root is refused with a clear error. Missing
folders are created one at a time with mkdir, which never follows a link.

The check guards against folders that arrive with links in them, not against a process that
swaps a folder for a link while we write (that needs openat() everywhere).

``root_for`` picks the trusted root a write goes through: the store for what lands inside it
(the mask editor's exports), the cache folder for the caches; a path the user named outside
every root is the user's own and is written as named.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ovgrasp_studio.errors import InvalidInputError


class UnsafePathError(InvalidInputError):
    """A path below a trusted root goes through a symbolic link, or through something not a folder."""


def _refuse(path: Path, what: str) -> UnsafePathError:
    return UnsafePathError(
        f"{path} is {what}; refusing to read or write through it",
        hint="session and results folders must hold real files and folders only: replace the link with "
             "a copy of what it points at, or delete it",
    )


def root_for(path: str | os.PathLike, *roots: str | os.PathLike) -> Path | None:
    """The first of ``roots`` that ``path`` lies below (compared as absolute paths, '..'
    resolved in the text, links not followed), else None. Pass the path on as
    ``Path(os.path.abspath(path))`` so that inside() sees it in the same form."""
    absolute = Path(os.path.abspath(path))
    for root in roots:
        root = Path(os.path.abspath(root))
        if absolute == root or root in absolute.parents:
            return root
    return None


def inside(root: str | os.PathLike, path: str | os.PathLike, *, create_dirs: bool = False) -> Path:
    """``path`` unchanged, once no component of it below ``root`` is a symbolic link (the last
    one included) and every component but the last is a folder. ``create_dirs`` creates the
    missing parent folders (as real folders); otherwise a missing component ends the check,
    since nothing below it exists to be a link."""
    root, path = Path(root), Path(path)
    try:
        parts = path.relative_to(root).parts
    except ValueError:
        raise UnsafePathError(f"{path} is outside {root}") from None
    if ".." in parts:
        raise UnsafePathError(f"{path} climbs out of {root} ('..')")
    current = root
    for i, part in enumerate(parts):
        current = current / part
        last = i == len(parts) - 1
        try:
            st = os.lstat(current)
        except FileNotFoundError:
            if last or not create_dirs:
                return path
            try:
                os.mkdir(current)
            except FileExistsError:      # made meanwhile by another writer: check what it is
                pass
            st = os.lstat(current)
        if stat.S_ISLNK(st.st_mode):
            raise _refuse(current, "a symbolic link")
        if not last and not stat.S_ISDIR(st.st_mode):
            raise _refuse(current, "not a folder")
    return path
