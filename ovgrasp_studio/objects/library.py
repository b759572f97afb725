"""The object library: list and load objects by name.

Names are ``<category>/<NNN>`` for procedural instances (NNN = 000-059; splits in
``objects/splits.py``: 000-019 train, 020-039 validation, 040-059 test) and
``packaged/<source>_<thing>`` for real meshes from installed packages. Listing never builds a mesh; loading builds once per process (memoised).
"""

from __future__ import annotations

import difflib
import functools
import re
from dataclasses import dataclass

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.objects import packaged
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.objects.procedural import N_INSTANCES, SPECS, build_instance, split_of
from ovgrasp_studio.objects.splits import INSTANCE_SPLITS

SPLITS = (*INSTANCE_SPLITS, "packaged")
_LIST_HINT = "run `ovgrasp-studio objects list` to see every object"
_PROCEDURAL_NAME = re.compile(r"^([a-z_]+)/(\d{1,3})$")


@dataclass(frozen=True)
class ObjectInfo:
    name: str
    category: str
    parts: tuple[str, ...]
    split: str
    source: str
    display_name: str = ""


def categories(include_packaged: bool = False) -> dict[str, tuple[str, ...]]:
    """Category -> part names: the 10 procedural categories (CAT10); with
    ``include_packaged`` also the categories only packaged meshes have."""
    out = {name: spec.parts for name, spec in SPECS.items()}
    if include_packaged:
        for spec in packaged.available():
            out.setdefault(spec.category, spec.parts)
    return out


def _procedural_infos() -> list[ObjectInfo]:
    return [ObjectInfo(f"{name}/{i:03d}", name, spec.parts, split_of(i), "procedural", spec.display_name)
            for name, spec in SPECS.items() for i in range(N_INSTANCES)]


def _packaged_infos() -> list[ObjectInfo]:
    return [ObjectInfo(s.name, s.category, s.parts, "packaged", f"{s.package}:{s.relpath}", s.category)
            for s in packaged.available()]


def list_objects(category: str | None = None, split: str | None = None) -> list[ObjectInfo]:
    """Objects in the library, optionally of one category and/or split; cheap (no meshes)."""
    if split is not None and split not in SPLITS:
        raise InvalidInputError(f"unknown split {split!r}", hint=f"use one of {', '.join(SPLITS)}")
    infos = _procedural_infos() + _packaged_infos()
    if category is not None:
        known = sorted({info.category for info in infos})
        if category not in known:
            close = difflib.get_close_matches(category, known, n=3)
            raise NotFoundError(f"unknown category {category!r}" + (f"; did you mean {', '.join(close)}?" if close else ""),
                                hint=f"categories are {', '.join(known)}")
        infos = [info for info in infos if info.category == category]
    if split is not None:
        infos = [info for info in infos if info.split == split]
    return infos


def canonical_name(name: str) -> str:
    """``mug/3`` -> ``mug/003``; other names unchanged."""
    match = _PROCEDURAL_NAME.match(name.strip())
    if match and match.group(1) in SPECS:
        return f"{match.group(1)}/{int(match.group(2)):03d}"
    return name.strip()


def _not_found(name: str) -> NotFoundError:
    names = sorted({info.name for info in list_objects()} | set(packaged.PACKAGED))
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.5)
    message = f"no object named {name!r}" + (f"; closest: {', '.join(close)}" if close else "")
    return NotFoundError(message, hint=_LIST_HINT)


def load_object(name: str) -> ObjectModel:
    """The object called ``name`` (see the module docstring). Memoised: treat the returned
    mesh as read-only (copy it before changing it)."""
    if not isinstance(name, str):
        raise InvalidInputError(f"object name must be a string, got {type(name).__name__}", hint=_LIST_HINT)
    return _load(canonical_name(name))


@functools.lru_cache(maxsize=128)
def _load(name: str) -> ObjectModel:
    if name in packaged.PACKAGED:
        return packaged.load_packaged(name)   # says which package to install if it is missing
    match = _PROCEDURAL_NAME.match(name)
    if match and match.group(1) in SPECS and int(match.group(2)) < N_INSTANCES:
        return build_instance(match.group(1), int(match.group(2)))
    raise _not_found(name)
