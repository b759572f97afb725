"""Shared helpers of the studio tests: copies of the synthetic session (support/synthetic.py)
with failures of each kind planted in them.

A mask correction on such a copy is applied by the pipeline's own resume (the real re-fuse,
re-rank, re-judge): the synthetic stand-ins only built the upstream stages.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np



def copy_session(store_root, session_id: str, new_id: str, edit=None, dest_root=None) -> str:
    """A copy of a session folder under a new id, in ``dest_root`` (default: the same store);
    ``edit(path)`` may change its files."""
    root = Path(store_root)
    dest = Path(dest_root) if dest_root is not None else root
    shutil.copytree(root / session_id, dest / new_id, ignore=shutil.ignore_patterns(".lock", "recording.rrd"))
    manifest_path = dest / new_id / "session.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["id"] = new_id
    manifest_path.write_text(json.dumps(manifest))
    if edit is not None:
        edit(dest / new_id)
    return new_id


def fail_best_grasp(path: Path, reason: str = "slipped_during_lift") -> None:
    """Make the stored g*'s cached MuJoCo outcome a failure (a geometric miss)."""
    best = json.loads((path / "stages/rank/best.json").read_text())["best"]
    outcomes_path = path / "stages/simulate/outcomes.json"
    outcomes = json.loads(outcomes_path.read_text())
    outcomes[best] |= {"success": False, "reason": reason, "detail": "edited by the studio tests"}
    outcomes_path.write_text(json.dumps(outcomes))


def hold_by_wrong_part(path: Path) -> None:
    """g* held, but by the body, its contacts on the body's vertices farthest from the asked-for
    part: a semantic miss."""
    import trimesh

    from ovgrasp_studio.objects.library import load_object

    obj = load_object(json.loads((path / "session.json").read_text())["inputs"]["object"])
    part = json.loads((path / "stages/parse/target.json").read_text())["part"]
    body = obj.part_mesh("body").vertices
    far = body[np.argsort(trimesh.proximity.closest_point(obj.part_mesh(part), body)[1])[-2:]]
    best = json.loads((path / "stages/rank/best.json").read_text())["best"]
    outcomes_path = path / "stages/simulate/outcomes.json"
    outcomes = json.loads(outcomes_path.read_text())
    outcomes[best] |= {"success": True, "reason": "success", "finger_parts": ["body", "body"],
                       "finger_points": far.round(4).tolist()}
    outcomes_path.write_text(json.dumps(outcomes))


def link_session(store_root, session_id: str, new_id: str, dest_root=None, ignore=("recording.rrd",)) -> str:
    """A copy of a session whose files are hard links to the original's (cheap: a store of 1000
    sessions from a few). Safe because the store only ever replaces files (atomic renames),
    never writes into one; the manifest is written anew under the new id."""
    import os

    root = Path(store_root)
    dest = Path(dest_root) if dest_root is not None else root
    shutil.copytree(root / session_id, dest / new_id, copy_function=os.link,
                    ignore=shutil.ignore_patterns(".lock", *ignore))
    manifest_path = dest / new_id / "session.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["id"] = new_id
    manifest_path.unlink()                       # a new file, not the linked original's
    manifest_path.write_text(json.dumps(manifest))
    return new_id
