"""Command-line flags made from a config dataclass: one flag per field, its type, choices,
help and default read from the field (configs.knob), so nothing is typed twice.

A flag left out parses to None and the config keeps its own default; ``given(args, cls)``
returns only what the user typed, so a default lives in the dataclass alone. Field names map
to flags as ``tau_s`` -> ``--tau-s`` unless the field names another (``n_views`` -> ``--views``).
Booleans get ``--name/--no-name``; tuples a comma-separated list.

Why not tyro or simple-parsing: both derive flag names from the field path (``--pipeline.n-views``)
and would rename the flags users already type; argparse with this small reader keeps them.
"""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing

from ovgrasp_studio.errors import OvgraspError


def flag_name(f: dataclasses.Field) -> str:
    return "--" + f.metadata.get("flag", f.name).replace("_", "-")


def _base_type(hint):
    """(scalar type, is_tuple) of a field's annotation, Optional unwrapped."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return _base_type(args[0])
    if origin is tuple:
        return typing.get_args(hint)[0], True
    return hint, False


def _split(text: str, cast) -> tuple:
    return tuple(cast(x.strip()) for x in text.split(",") if x.strip())


def _list_of(cast, what: str):
    def parse(text: str) -> tuple:
        try:
            return _split(text, cast)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of {what}s (e.g. 5,10,25)")
    return parse


def _shown(value) -> str:
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value)
    return "none" if value is None else str(value).lower() if isinstance(value, bool) else str(value)


def add_flags(parser, cls, *, defaults=None, default_note: str | None = None, skip: tuple[str, ...] = (),
              dest_prefix: str = "") -> None:
    """One flag per field of dataclass ``cls`` (nested dataclass fields are skipped: add them
    with their own call). The help shows each default of ``defaults`` (an instance; default
    cls()), or ``default_note`` where the default is not the dataclass's (e.g. "the session's")."""
    hints = typing.get_type_hints(cls)
    defaults = defaults if defaults is not None else cls()
    group = parser.add_argument_group(cls.__name__)
    for f in dataclasses.fields(cls):
        if f.name in skip or dataclasses.is_dataclass(hints[f.name]):
            continue
        scalar, is_tuple = _base_type(hints[f.name])
        help_text = f.metadata.get("help", "")
        default = getattr(defaults, f.name)
        shown = default_note if default_note is not None else _shown(default)
        kwargs = {"dest": dest_prefix + f.name, "default": None, "help": f"{help_text} (default {shown})".strip()}
        if scalar is bool and not is_tuple:
            kwargs["action"] = argparse.BooleanOptionalAction
        else:
            kwargs["type"] = _list_of(scalar, scalar.__name__) if is_tuple else scalar
            if "choices" in f.metadata:
                kwargs["choices"] = f.metadata["choices"]
            if is_tuple:
                kwargs["metavar"] = "A,B,..."
        group.add_argument(flag_name(f), **kwargs)


def given(args, cls, *, dest_prefix: str = "") -> dict:
    """The fields of ``cls`` the user gave a flag for."""
    out = {}
    for f in dataclasses.fields(cls):
        value = getattr(args, dest_prefix + f.name, None)
        if value is not None:
            out[f.name] = value
    return out


def unreachable(cls, parser: argparse.ArgumentParser, *, skip: tuple[str, ...] = ()) -> list[str]:
    """Fields of ``cls`` (nested ones as ``outer.inner``) that no flag of ``parser`` sets."""
    flags = {opt for action in parser._actions for opt in action.option_strings}
    missing = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        if dataclasses.is_dataclass(hints[f.name]):
            missing += [f"{f.name}.{m}" for m in unreachable(hints[f.name], parser)]
        elif flag_name(f) not in flags:
            missing.append(f.name)
    return missing


def csv(text, cast=str, what="value") -> tuple | None:
    """A comma-separated flag value that is not a config field (e.g. --methods)."""
    if text is None:
        return None
    try:
        return _split(text, cast)
    except ValueError:
        raise OvgraspError(f"{text!r} is not a comma-separated list of {what}s", hint="e.g. 5,10,25") from None
