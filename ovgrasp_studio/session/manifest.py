"""session.json: the manifest of one session, the record the store trusts.

Schema (version 1)::

    {"schema_version": 1, "id": ..., "kind": "observation" | "pipeline" | ...,
     "created": iso8601, "updated": iso8601, "status": "running" | "complete" | "partial" | "failed",
     "inputs": {...}, "params": {...}, "software": {...}, "models": {...},
     "stages": {name: {"status": "running" | "complete" | "failed" | "skipped", "started", "finished",
                       "duration_ms", "input_hash", "params", "outputs": [relative paths],
                       "summary": {...} small per-stage results shown by the CLI,
                       "error": str | None}},
     "variants": {name: {...}}}

A session whose status is "running" but whose lock nobody holds was interrupted; the
store reports it as "interrupted" and ``--resume`` continues from its last complete stage.
"""

from __future__ import annotations

import hashlib
import json
import platform
import time
from importlib import metadata

from ovgrasp_studio.errors import InvalidInputError

SCHEMA_VERSION = 1
STAGE_STATUSES = ("running", "complete", "failed", "skipped")


def now_iso() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def software_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for dist in ("ovgrasp-studio", "numpy", "torch", "mujoco", "trimesh", "rerun-sdk", "open3d"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    return versions


def new_manifest(session_id: str, kind: str, inputs: dict, params: dict) -> dict:
    stamp = now_iso()
    return {
        "schema_version": SCHEMA_VERSION,
        "id": session_id,
        "kind": kind,
        "created": stamp,
        "updated": stamp,
        "status": "running",
        "inputs": inputs,
        "params": params,
        "software": software_versions(),
        "models": {},
        "stages": {},
        "variants": {},
    }


def input_hash(*parts) -> str:
    """Stable hash of JSON-able stage inputs: a changed hash means the stage is stale."""
    blob = json.dumps(parts, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def check_manifest(data, where: str) -> dict:
    """Validate what was read from session.json; raise a clear error on anything off."""
    if not isinstance(data, dict):
        raise InvalidInputError(f"{where}: manifest is not a JSON object")
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        raise InvalidInputError(
            f"{where}: manifest schema version {version!r}, this ovgrasp-studio reads {SCHEMA_VERSION}",
            hint="re-create the session with this version, or open it with the version that wrote it",
        )
    for key, kind in (("id", str), ("status", str), ("stages", dict), ("inputs", dict), ("params", dict)):
        if not isinstance(data.get(key), kind):
            raise InvalidInputError(f"{where}: manifest field {key!r} is missing or not a {kind.__name__}")
    for name, stage in data["stages"].items():
        if not isinstance(stage, dict) or stage.get("status") not in STAGE_STATUSES:
            raise InvalidInputError(f"{where}: stage {name!r} has no valid status")
    return data
