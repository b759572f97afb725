"""Frozen config dataclasses <-> plain JSON dicts, strictly (unknown keys are an error)."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, TypeVar

from ovgrasp_studio.errors import InvalidInputError

T = TypeVar("T")


def config_to_dict(config) -> dict[str, Any]:
    """Nested dataclasses -> dict of JSON types (tuples become lists)."""
    out = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            value = config_to_dict(value)
        elif isinstance(value, tuple):
            value = list(value)
        out[f.name] = value
    return out


def config_from_dict(cls: type[T], data: dict[str, Any], where: str = "config") -> T:
    """Inverse of ``config_to_dict``; missing keys take the defaults, unknown ones are refused."""
    if not isinstance(data, dict):
        raise InvalidInputError(f"{where} must be a JSON object, got {type(data).__name__}",
                                "regenerate the file with the current version of ovgrasp-studio")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise InvalidInputError(f"{where} has unknown keys {unknown} for {cls.__name__}",
                                "the file was written by another version; retrain or use the matching version")
    kwargs = {}
    for name, value in data.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            value = config_from_dict(hint, value, f"{where}.{name}")
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[name] = value
    return cls(**kwargs)
