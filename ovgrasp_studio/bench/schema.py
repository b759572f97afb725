"""The results folder's layout and schema version (one place, so readers and writers agree).

    <out>/run.json            schema, config, command, machine, status, "sessions": [...]
    <out>/trials/<id>.json    one finished (or errored) trial each, written atomically
    <out>/table2.json ...     derived: tables, robustness, what-if, sweep (+ .md, .png)

A trial file is the unit of resumption: its name is the trial id, so a trial can be
recorded once only and a resumed run skips every id whose file says "ok".
"""

from __future__ import annotations

import json
from pathlib import Path

from ovgrasp_studio.errors import InvalidInputError

# 2: SAR by the finger contacts' distance to the part (trial outcomes store contact positions)
SCHEMA = 2
RUN_FILE = "run.json"
TRIALS_DIR = "trials"


def read_json(path: Path, what: str) -> dict:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise
    except (OSError, ValueError) as exc:
        raise InvalidInputError(f"{path} is not a readable {what} ({exc})",
                                hint="it may be damaged; delete it to re-run that part") from None
    if not isinstance(data, dict):
        raise InvalidInputError(f"{path} is not a {what} (a JSON object is expected)")
    check_schema(data, path)
    return data


def check_schema(record: dict, path) -> None:
    version = record.get("schema")
    if version == SCHEMA:
        return
    if isinstance(version, int) and version < SCHEMA or version is None:
        raise InvalidInputError(
            f"{path} was written by an older benchmark (results schema {version or 0}; this version reads {SCHEMA})",
            hint="re-run into a new folder (--out), or delete the old results folder")
    raise InvalidInputError(f"{path} has results schema {version!r}; this version reads {SCHEMA}",
                            hint="use the ovgrasp-studio version that wrote it, or re-run into a new --out")
