"""Every config record <-> plain JSON, one strict serialiser, migrations keyed on a version.

A config is a frozen dataclass; nested dataclasses nest, tuples are stored as lists. Reading is
strict: an unknown key is an error (a file from another version must not be half-read), a
missing key takes today's default. A record stored at an older schema version is first moved to
today's by the class's ``MIGRATIONS`` (``{version: function(dict) -> dict}``, each taking a
record of that version to the next), so ``from_dict(cls, {})`` is always ``cls()``, and a
legacy default lives in exactly one migration instead of in every reader.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, TypeVar

from ovgrasp_studio.errors import InvalidInputError

T = TypeVar("T")


def schema_version(cls) -> int:
    return int(getattr(cls, "SCHEMA_VERSION", 1))


def to_dict(config) -> dict[str, Any]:
    """Nested dataclasses -> dict of JSON types (tuples become lists)."""
    out = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            value = to_dict(value)
        elif isinstance(value, tuple):
            value = list(value)
        out[f.name] = value
    return out


def migrate(cls, data: dict[str, Any], version: int | None, where: str = "config") -> dict[str, Any]:
    """``data`` written at schema ``version`` (None: today's) moved to today's layout."""
    current = schema_version(cls)
    version = current if version is None else version
    if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version <= current:
        raise InvalidInputError(f"{where} has schema version {version!r}; this ovgrasp-studio reads 1..{current}",
                                "it was written by a newer version: open it with that version")
    migrations = getattr(cls, "MIGRATIONS", {})
    for v in range(version, current):
        data = migrations[v](dict(data))
    return data


def from_dict(cls: type[T], data: dict[str, Any], where: str = "config", *, version: int | None = None) -> T:
    """Inverse of ``to_dict``: missing keys take the defaults, unknown ones are refused."""
    if not isinstance(data, dict):
        raise InvalidInputError(f"{where} must be a JSON object, got {type(data).__name__}",
                                "regenerate the file with the current version of ovgrasp-studio")
    data = migrate(cls, data, version, where)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise InvalidInputError(f"{where} has unknown keys {unknown} for {cls.__name__}",
                                "the file was written by another version; use the matching version")
    kwargs = {}
    for name, value in data.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            value = from_dict(hint, value, f"{where}.{name}")
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[name] = value
    return cls(**kwargs)


def knob(default, help: str, *, flag: str | None = None, choices=None):
    """A config field with what its command-line flag needs (cli/flags.py reads it): the help
    text, the flag's name where it differs from the field's (``n_views`` -> ``--views``), its
    choices. The default is written here once; the help shows it from the field."""
    meta = {"help": help}
    if flag is not None:
        meta["flag"] = flag
    if choices is not None:
        meta["choices"] = tuple(choices)
    return dataclasses.field(default=default, metadata=meta)
