"""Shared helpers of the studio tests: synthetic sessions (tests/test_recording_session.py's
stage graph with model stand-ins), copies of them, and a re-run that honours mask corrections.

The stand-in fuse of test_recording_session ignores corrections; ``studio_fuse`` runs the real
Eq. (3)–(4) (grounding.fusion) on the session's views, masks, scores and corrections, so the
mask editor's apply → re-fuse → re-rank → re-judge path runs the real fusion and ranking.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np

from test_recording_session import SYNTHETIC_STAGES

from ovgrasp_studio.pipeline.graph import RunContext, run_stages
from ovgrasp_studio.pipeline.models import ModelRegistry
from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.pipeline.source import Source
from ovgrasp_studio.session import SessionStore


def studio_fuse(ctx):
    from ovgrasp_studio.grounding.fusion import fuse
    from ovgrasp_studio.notebook.corrections import fusion_inputs

    result = fuse(fusion_inputs(ctx), ctx.params.tau_s)
    ctx.session.save_array("fuse", "point_scores", result.point_score.astype(np.float32))
    ctx.session.save_array("fuse", "point_view", result.source_view.astype(np.int32))
    ctx.session.save_json("fuse", "best_masks", {"views": [
        {"view": v, "mask": int(result.chosen[v]), "score": None if not np.isfinite(s) else float(s)}
        for v, s in enumerate(result.view_scores)]})
    return {"covered_points": int(np.isfinite(result.point_score).sum())}


STUDIO_STAGES = [dataclasses.replace(s, run=studio_fuse) if s.name == "fuse" else s for s in SYNTHETIC_STAGES]


def synthetic_resume(session_id, *, store_root=None, progress=False):
    """run.resume over the synthetic stage graph (stand-ins for the model stages)."""
    session = SessionStore(store_root).open(session_id, write=True)
    try:
        params = PipelineParams.from_dict(session.manifest["params"])
        source = Source.from_inputs(session.manifest["inputs"])
        ctx = RunContext(session=session, params=params, inputs=session.manifest["inputs"], models=ModelRegistry(),
                         source=source, progress=False)
        session.manifest["status"] = "running"
        session.save_manifest()
        ran = run_stages(ctx, STUDIO_STAGES, has_ground_truth=source.has_ground_truth)
        session.finish("complete")
        return {"session": session_id, "stages": ran}
    finally:
        session.close()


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
    import numpy as np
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


def test_copies_carry_the_failures_they_were_given(studio_store):
    from ovgrasp_studio.pipeline.live import LiveSession

    root, ids = studio_store
    kinds = {k: LiveSession.load(sid, root).verdict(LiveSession.load(sid, root).rank())["failure_type"]
             for k, sid in ids.items()}
    assert kinds == {"success": "success", "geometric": "geometric_miss", "semantic": "semantic_miss"}
