"""A scene spec file: which library objects stand on the table, written down once.

    {"objects": ["mug/003", "bowl/041"]}

is the same scene as ``--object mug/003 --object bowl/041`` (1-4 objects; the placement comes
from the run's seed, as with --object). JSON only (nothing is executed or unpickled); an
unknown key, a name that is no library object, or a file that is not such an object is
refused with what to write instead.
"""

from __future__ import annotations

import json
from pathlib import Path

from ovgrasp_studio.errors import InvalidInputError, NotFoundError

EXAMPLE = '{"objects": ["mug/003", "bowl/041"]}'
MAX_BYTES = 64 * 1024


def read_scene_spec(path) -> list[str]:
    """The object names of the scene spec at ``path`` (validated, not yet loaded)."""
    path = Path(path)
    if not path.is_file():
        raise NotFoundError(f"no scene spec file at {path}", hint=f"write one, e.g. {EXAMPLE}")
    if path.stat().st_size > MAX_BYTES:
        raise InvalidInputError(f"{path} is {path.stat().st_size} bytes: not a scene spec",
                                hint=f"a scene spec is a small JSON object, e.g. {EXAMPLE}")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"{path} is not JSON: {str(exc).splitlines()[0]}", hint=f"e.g. {EXAMPLE}") from exc
    if not isinstance(data, dict) or set(data) != {"objects"}:
        keys = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise InvalidInputError(f"{path} must be an object with the one key 'objects' (got {keys})",
                                hint=f"e.g. {EXAMPLE}")
    names = data["objects"]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n.strip() for n in names):
        raise InvalidInputError(f"{path}: 'objects' must be a list of 1-4 library object names",
                                hint=f"e.g. {EXAMPLE}; `ovgrasp-studio objects list` shows the names")
    return [n.strip() for n in names]
