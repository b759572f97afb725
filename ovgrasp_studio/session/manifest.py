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
    # the fields the index and the listings read: one wrong type must not break them
    for key, value in [(k, data.get(k)) for k in ("kind", "created", "updated")] + \
            [(f"inputs.{k}", data["inputs"].get(k)) for k in ("object", "category", "instruction", "source")]:
        if value is not None and not isinstance(value, str):
            raise InvalidInputError(f"{where}: manifest field {key!r} is a {type(value).__name__}, not text")
    variants = data.get("variants")          # read by rerank, the recording and the studio's browsers
    if variants is not None and not (isinstance(variants, dict) and all(isinstance(v, dict) for v in variants.values())):
        raise InvalidInputError(f"{where}: manifest field 'variants' is not a mapping of names to variant records")
    seed = data["inputs"].get("seed")
    if seed is not None:
        check_seed(seed, f"{where}: inputs.seed")
    rel = data.get("index_candidates")
    if rel is not None and (not isinstance(rel, str) or rel.startswith("/") or ".." in rel.split("/")):
        raise InvalidInputError(f"{where}: index_candidates {rel!r:.60} is not a path inside the session")
    return data


MAX_SEED = 2**32 - 1     # numpy's legacy seeding and every stage's seed arithmetic stay in range


def check_seed(seed, what: str = "--seed") -> int:
    """A seed is an integer in [0, 2**32 - 1]; anything else is a clear error (not an overflow later)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise InvalidInputError(f"{what} {seed!r:.40} is not an integer between 0 and {MAX_SEED}",
                                hint="e.g. --seed 0")
    return seed
