"""One trial = one pipeline session: the function every executor runs (in-process, in a
worker process, or as a Ray task). It never raises: an error becomes the trial's record.

Occlusion (Fig. 2a) is the one perturbation the pipeline has no parameter for: the trial
runs the observe stage alone, keeps the part of the observed cloud on one side of a random
plane (``visible_ratio`` of its points, ground-truth labels with them), notes that in the
session (``stages/observe/occlusion.json`` and an annotation), then resumes the session, so
every later stage sees the occluded cloud. The ratio is of the surface the camera saw.

Table IV and Fig. 2 trials (GRID_KINDS) report g* alone, so their sessions run the method
(observe … rank) and simulate g* only (bench/judging.judge_g_star): the same verdict at a
hundredth of the MuJoCo time, which is what makes 50 trials a cell affordable on 2 cores.
Their sessions have no simulate/judge stages (status "partial") and no recording.
"""

from __future__ import annotations

import time
import traceback

import numpy as np

from ovgrasp_studio.bench.suite import GRID_KINDS

_MODELS = None          # one ModelRegistry per process, built on its first trial


def models():
    global _MODELS
    if _MODELS is None:
        from ovgrasp_studio.pipeline.models import ModelRegistry

        _MODELS = ModelRegistry()
    return _MODELS


def base_record(spec: dict) -> dict:
    from ovgrasp_studio.bench.schema import SCHEMA

    return {"schema": SCHEMA, "trial": spec["id"], "kind": spec["kind"], "category": spec["category"],
            "object": spec["object"], "instruction": spec["instruction"], "part": spec["part"],
            "seed": spec["seed"], "level": spec.get("level", {}), "session": None,
            "suite": spec.get("suite") or "", "scene": list(spec.get("scene") or ()), "meant": spec.get("meant")}


def error_record(spec: dict, message: str, wall_s: float | None = None) -> dict:
    """The record of a trial that produced none itself (its worker died, or Ray lost it)."""
    return base_record(spec) | {"status": "error", "error": message, "wall_s": wall_s}


def run_trial(spec: dict, store_root: str) -> dict:
    """Run ``spec`` (a Trial as a dict) into ``store_root``; returns the trial record."""
    started = time.perf_counter()
    record = base_record(spec)
    try:
        result = _run(spec, store_root)
        if spec["kind"] in GRID_KINDS:
            return _grid_record(record, result, spec, store_root, started)
        best = result.get("best") or {}
        outcome = best.get("outcome") or {}
        record |= {"status": "ok", "session": result["session"], "failure_type": result["failure_type"],
                   "best": best.get("index"), "success": outcome.get("success"),
                   "semantic_ok": outcome.get("semantic_ok"), "fingers_on_part": outcome.get("fingers_on_part"),
                   "timings_ms": result["timings_ms"],
                   "error": None}
        if "occlusion" in result:
            record["occlusion"] = result["occlusion"]
        record["asked"] = judge_asked(result["session"], store_root, spec["part"], spec.get("meant"))
    except BaseException as exc:                       # noqa: BLE001 - a trial's failure is data
        if isinstance(exc, KeyboardInterrupt):
            raise
        from ovgrasp_studio.bench.judging import AskJudge
        from ovgrasp_studio.generation.antipodal_cloud import NoAntipodalPairError
        from ovgrasp_studio.perception.segment_scene import NoSupportPlaneError

        # the method's answer on this view, not a crash: no grasp (the antipodal baseline found no
        # contact pair; the scene segmentation found no table under a crowded scene)
        if isinstance(exc, (NoAntipodalPairError, NoSupportPlaneError)):
            record |= {"status": "ok", "no_candidates": True, "failure_type": "no_grasp", "success": False,
                       "asked": AskJudge.no_grasp(), "error": None, "note": exc.message}
            record["wall_s"] = round(time.perf_counter() - started, 3)
            return record
        record |= {"status": "error", "error": f"{type(exc).__name__}: {exc}",
                   "traceback": traceback.format_exc(limit=8)[-4000:]}
    record["wall_s"] = round(time.perf_counter() - started, 3)
    return record


def _grid_record(record: dict, result: dict, spec: dict, store_root: str, started: float) -> dict:
    from ovgrasp_studio.bench.judging import judge_g_star

    verdict = judge_g_star(result["session"], store_root, spec["part"], spec.get("meant"))
    record |= {"status": "ok", "session": result["session"], "failure_type": verdict["failure_type"],
               "best": verdict["best"], "success": verdict["success"], "timings_ms": result["timings_ms"],
               "asked": verdict, "judged": "g* alone", "error": None}
    if "occlusion" in result:
        record["occlusion"] = result["occlusion"]
    record["wall_s"] = round(time.perf_counter() - started, 3)
    return record


def judge_asked(session_id: str, store_root: str, part: str | None, meant: dict | None = None) -> dict | None:
    """g* judged against the part (and, in a scene, the object) the trial asked (bench/judging.py);
    None when nothing was simulated."""
    from ovgrasp_studio.bench.judging import AskJudge
    from ovgrasp_studio.pipeline.live import LiveSession

    live = LiveSession.load(session_id, store_root)
    if live.outcomes is None:
        return None
    ranking = live.rank()
    return AskJudge.of(live, part, meant).verdict(ranking.best, ranking.mode)


def _run(spec: dict, store_root: str) -> dict:
    from ovgrasp_studio.pipeline.params import PipelineParams
    from ovgrasp_studio.pipeline.run import resume, run_pipeline
    from ovgrasp_studio.pipeline.source import Source
    from ovgrasp_studio.recording import record_result

    params = PipelineParams.from_dict(spec["params"])
    if spec.get("mesh"):                             # a --mesh-dir object of the real suite
        mesh = spec["mesh"]
        source = Source.mesh(mesh["path"], parts=mesh["parts"], scale=mesh["scale"])
    else:                                            # a library object, or a clutter scene of them
        source = Source.library(list(spec["scene"]) if spec.get("scene") else spec["object"])
    grid = spec["kind"] in GRID_KINDS
    stop = "rank" if grid else None              # a grid trial simulates g* alone (judging.judge_g_star)
    options = dict(store_root=store_root, progress=False, models=models(), keep_sam_embeddings=False)

    def finish(result: dict) -> dict:
        return result if grid else record_result(result, store_root=store_root, progress=False)

    ratio = spec.get("level", {}).get("visible_ratio")
    if ratio is None or ratio >= 1.0:
        return finish(run_pipeline(source, spec["instruction"], params, stop_after=stop, **options))
    partial = run_pipeline(source, spec["instruction"], params, stop_after="parse", **options)
    occlusion = occlude_session(partial["session"], store_root, ratio, seed=params.seed)
    return finish(resume(partial["session"], stop_after=stop, **options)) | {"occlusion": occlusion}


def occlude_session(session_id: str, store_root, ratio: float, seed: int) -> dict:
    """Keep ``ratio`` of the observed points: those below a random plane (ground truth kept with them)."""
    from ovgrasp_studio.pipeline.files import StageFiles
    from ovgrasp_studio.session import SessionStore

    session = SessionStore(store_root).open(session_id, write=True)
    try:
        files = StageFiles(session)
        points = files.points()
        rng = np.random.default_rng([seed, 7_001])
        direction = rng.normal(size=3)
        direction[2] = abs(direction[2]) * 0.25          # mostly sideways cuts, as a nearby occluder makes
        direction /= np.linalg.norm(direction)
        height = points.astype(np.float64) @ direction
        keep = height <= np.quantile(height, ratio)
        info = {"visible_ratio": float(ratio), "kept": int(keep.sum()), "observed": int(len(points)),
                "plane_normal": direction.round(6).tolist(), "seed": seed}
        files.write_occlusion(keep, info)
        session.add_annotation("occlusion", info, reason="bench Fig. 2a: planar occlusion of the observed cloud")
        session.save_manifest()
    finally:
        session.close()
    return info
