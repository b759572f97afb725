"""Run the stage graph into a session, resume it, or re-rank it as a named variant."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.pipeline import evaluation
from ovgrasp_studio.pipeline.files import StageFiles
from ovgrasp_studio.pipeline.graph import RunContext, run_stages
from ovgrasp_studio.pipeline.models import default_models
from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.pipeline.source import Source
from ovgrasp_studio.pipeline.stages import STAGES, TIMING_KEYS, TIMING_STAGE
from ovgrasp_studio.pipeline.wording import held_words
from ovgrasp_studio.progress import StageLines
from ovgrasp_studio.session import Session, SessionStore


def _context(session: Session, params: PipelineParams, source: Source, progress: bool, models=None) -> RunContext:
    return RunContext(session=session, params=params, inputs=session.manifest["inputs"],
                      models=models or default_models(), source=source, progress=progress)


def run_pipeline(source: Source, instruction: str, params: PipelineParams = PipelineParams(), *,
                 store_root=None, progress: bool = True, models=None, stop_after: str | None = None,
                 keep_sam_embeddings: bool = True) -> dict:
    """A new session from ``source`` and ``instruction``, every stage run and stored.

    ``stop_after`` runs the graph up to and including that stage and leaves the session
    "partial": `run --resume` continues it later (e.g. once the generator is trained).
    ``keep_sam_embeddings=False`` does not keep SAM's embeddings in the session (4 MB each;
    pipeline/sam_embeddings.py), for runs that will not be re-segmented (bench trials).
    """
    models = models or default_models()
    loaded_before = frozenset(models.load_ms)   # a warm process reports no load time for this run
    source.check_instruction(models.parser().parse(instruction))   # unreadable or off-scene: before a session
    models.prefetch(params)                     # torch models load while observe, views and SAM run
    if params.tau_s is None:
        params = replace(params, tau_s=models.default_tau_s(params))
    store = SessionStore(store_root)
    inputs = source.inputs | {"instruction": instruction, "seed": params.seed}
    if source.kind == "object" and "object" in inputs:
        from ovgrasp_studio.objects.library import load_object

        # the object's own category: a packaged mesh's name starts "packaged/", its category does not
        inputs["category"] = load_object(inputs["object"]).category       # memoised: Source.library loaded it
    session = store.create("pipeline", inputs, params.to_dict(), label=source.label)
    session.manifest["params_version"] = PipelineParams.SCHEMA_VERSION
    try:
        try:
            source.copy_into(session)
            session.save_manifest()
        except BaseException:
            session.finish("failed")       # not left "running" with half its inputs
            raise
        return _execute(session, params, source, progress, models, stop_after, loaded_before,
                        keep_sam_embeddings)
    finally:
        session.close()


def resume(session_id: str, *, store_root=None, progress: bool = True, models=None,
           stop_after: str | None = None, keep_sam_embeddings: bool = True) -> dict:
    """Continue an interrupted (or re-run a changed) session from its last current stage."""
    models = models or default_models()
    loaded_before = frozenset(models.load_ms)
    session = SessionStore(store_root).open(session_id, write=True)
    try:
        params = PipelineParams.of_session(session.manifest)
        _refuse_other_trial_protocol(session)
        source = Source.from_inputs(session.manifest["inputs"])
        source.ensure_copies(session)      # a run killed while copying its inputs
        return _execute(session, params, Source.from_inputs(session.manifest["inputs"]), progress, models,
                        stop_after, loaded_before, keep_sam_embeddings)
    finally:
        session.close()


def _refuse_other_trial_protocol(session: Session) -> None:
    """A session simulated by an older trial protocol is read as it is, never resumed by this one
    (its later stages, the rollouts, would be simulated by another protocol than its outcomes)."""
    if session.manifest["stages"].get("simulate", {}).get("status") != "complete":
        return
    from ovgrasp_studio.simulation.outcome import check_protocol

    check_protocol(StageFiles(session).outcomes() or [], f"session {session.id}",
                   hint="its outcomes, verdict and report can still be read; run the instruction again "
                        "as a new session to judge it by this protocol (docs/simulation.md, 'Protocols')")


def _execute(session: Session, params: PipelineParams, source: Source, progress: bool, models,
             stop_after: str | None = None, loaded_before: frozenset = frozenset(),
             keep_sam_embeddings: bool = True) -> dict:
    ctx = _context(session, params, source, progress, models)
    ctx.memo.update(loaded_before=loaded_before, keep_sam_embeddings=keep_sam_embeddings)
    session.manifest["status"] = "running"
    session.save_manifest()
    stages = STAGES
    if stop_after is not None:
        names = [s.name for s in STAGES]
        if stop_after not in names:
            raise OvgraspError(f"unknown stage {stop_after!r}", hint=f"stages: {', '.join(names)}")
        stages = STAGES[:names.index(stop_after) + 1]
    started = time.perf_counter()
    try:
        ran = run_stages(ctx, stages, has_ground_truth=source.has_ground_truth,
                         progress=StageLines(f"[{session.id}]") if progress else None)
    except BaseException:
        session.finish("failed")
        raise
    ctx.timings_ms["total"] = round((time.perf_counter() - started) * 1e3, 3)
    if stop_after is not None and stages is not STAGES:
        session.manifest["last_run"] = {"stages": ran, "timings_ms": ctx.timings_ms, "stopped_after": stop_after}
        session.finish("partial")
        return partial_record(session, ctx)
    session.manifest["index_candidates"] = "stages/judge/index_rows.json" if source.has_ground_truth else None
    if "index_rows" in ctx.memo:
        ctx.files.write_index_rows(ctx.memo["index_rows"])
    session.manifest["last_run"] = {"stages": ran, "timings_ms": ctx.timings_ms,
                                    "load_ms": dict(ctx.models.load_ms)}
    _summarise(session)
    session.finish("complete", candidates=ctx.memo.get("index_rows"))
    return result_record(session, ctx)


def _summarise(session: Session) -> None:
    """The manifest's index_summary (pipeline/index_summary.py); a record it cannot read leaves
    the summary out (the browser then says the session needs a refresh), never fails the run."""
    from ovgrasp_studio.pipeline import index_summary

    try:
        session.manifest[index_summary.KEY] = index_summary.from_files(session)
    except (OvgraspError, KeyError, TypeError, ValueError):
        session.manifest.pop(index_summary.KEY, None)


def partial_record(session: Session, ctx: RunContext) -> dict:
    """What a partial run (observe … fuse) found: the grounding, judged against the ground truth."""
    target = ctx.files.target()
    best = ctx.files.best_masks()
    best = best.to_record() if best is not None else None
    grounding = evaluation.grounding_check(ctx, ctx.params.tau_s) if best and ctx.source.has_ground_truth else None
    rrd = session.path / "recording.rrd"
    return {"session": session.id, "path": str(session.path), "recording": str(rrd) if rrd.exists() else None,
            "status": "partial", "stopped_after": session.manifest["last_run"]["stopped_after"],
            "instruction": session.manifest["inputs"]["instruction"],
            "target": {"object": target["object"], "part": target["part"], "prompt": target["prompt"]},
            "params": {"tau_s": ctx.params.tau_s}, "fusion": best, "grounding": grounding,
            "timings_ms": _timings(session, ctx)}


def _timings(session: Session, ctx: RunContext | None) -> dict:
    stages = session.manifest["stages"]
    out = {}
    for key in TIMING_KEYS:
        if ctx is not None and key in ctx.timings_ms:
            out[key] = ctx.timings_ms[key]
        else:
            record = stages.get(TIMING_STAGE.get(key, key)) or {}
            out[key] = record.get("duration_ms") if record.get("status") == "complete" else None
    if ctx is not None:
        out["total"] = ctx.timings_ms.get("total")
        # models loaded by this run (in prefetch's thread or on the way), apart from the stages
        before = ctx.memo.get("loaded_before", frozenset())
        out["load"] = round(sum(ms for name, ms in ctx.models.load_ms.items() if name not in before), 1)
    return out


def grounding_status(session: Session, files: StageFiles, best: dict) -> dict:
    """What the method itself can say about its grounding, ground truth or not: "ok", "unfamiliar"
    (the offline scorer was never trained on anything near the phrase; grounding.familiarity) or
    "no_target" (no point's S(p) clears tau_s: the best score and the tau_s that would admit it)."""
    status = {"status": "ok" if evaluation.scorer_familiar(session) else "unfamiliar",
              "familiarity": evaluation.score_familiarity(session)}
    if files.completed("fuse"):
        scores = files.point_scores(stored=True)
        finite = scores[np.isfinite(scores)]
        tau_s = best["params"]["tau_s"]
        if finite.size == 0 or float(finite.max()) <= tau_s:
            status |= {"status": "no_target", "best_point_score": float(finite.max()) if finite.size else None,
                       "tau_s": tau_s}
    return status


def result_record(session: Session, ctx: RunContext | None = None, stage: str = "rank",
                  judge_stage: str = "judge") -> dict:
    """The --json document of demo / run / rerank (read back from the files, as written)."""
    files = StageFiles(session)
    target = files.target()
    best = files.best(stage)
    poses = files.poses()
    simulated = session.manifest["stages"].get("simulate", {}).get("status") == "complete"
    verdict = files.verdict(judge_stage)
    record_best = None
    if best["best"] is not None:
        k = best["best"]
        outcome = None
        if simulated:
            o = files.outcomes()[k]
            outcome = {"success": o["success"], "reason": o["reason"], "detail": o.get("detail"),
                       "finger_parts": o["finger_parts"], "semantic_ok": verdict and verdict.get("semantic_ok"),
                       "fingers_on_part": verdict and verdict.get("fingers_on_part"),
                       "contact_dist_m": verdict and verdict.get("contact_dist_m")}
            # "reason" is MuJoCo's ("success" for any hold); "text" says whether it is on the asked part
            outcome["text"] = held_words(o["success"], o["reason"], outcome["semantic_ok"], target["part"])
        record_best = {"index": k, "pose": np.asarray(poses[k]).round(6).tolist(),
                       "score_final": best["score_final"], "score_sem": best["score_sem"],
                       "score_geo": best["score_geo"], "outcome": outcome}
    rrd = session.path / "recording.rrd"
    return {
        "session": session.id,
        "path": str(session.path),
        "recording": str(rrd) if rrd.exists() else None,
        "instruction": session.manifest["inputs"]["instruction"],
        "target": {"object": target["object"], "part": target["part"], "relation": target.get("relation"),
                   "prompt": target["prompt"]},
        "params": best["params"],
        "best": record_best,
        "failure": best["failure"],
        "ranking_mode": {"mode": best.get("mode", "semantic"), "note": best.get("note")},
        "failure_type": verdict["failure_type"] if verdict else None,
        "grounding": (verdict["grounding"] if verdict else {}) | grounding_status(session, files, best),
        "instance": verdict.get("instance") if verdict else None,
        "segmentation": _segmentation_summary(files),
        "candidates": int(len(poses)),
        "ranked": best["ranked"],
        "simulated": simulated,
        "ground_truth": session.manifest["inputs"].get("source") != "points",
        "timings_ms": _timings(session, ctx),
    }


def _segmentation_summary(files: StageFiles) -> dict | None:
    record = files.segmentation()
    if record is None:
        return None
    return {k: record.get(k) for k in ("table_z", "table_normal", "chosen", "rule", "warnings")} | {
        "clusters": len(record.get("clusters") or [])}


def rerank(session_id: str, *, variant: str | None = None, store_root=None, progress: bool = False,
           **changes) -> dict:
    """Re-rank a finished session for new (tau_s, delta, r_grip, w_sem) from its caches.

    Stored as a variant (``stages/rank@<variant>``, ``stages/judge@<variant>``); the original
    ranking is never touched. Nothing is re-sampled or re-simulated. ``progress``: a stage
    line each on stderr, with its time.
    """
    store = SessionStore(store_root)
    session = store.open(session_id, write=True)
    try:
        if session.status != "complete":
            raise OvgraspError(f"session {session_id} is {session.status}, not complete",
                               hint=f"finish it first: ovgrasp-studio run --resume {session_id}")
        base = PipelineParams.of_session(session.manifest)
        if session.manifest.get("kind") != "pipeline" or base.tau_s is None:
            raise OvgraspError(f"session {session_id} is not a finished pipeline run (kind "
                               f"{session.manifest.get('kind')!r}, tau_s {base.tau_s!r}): nothing to re-rank",
                               hint="re-rank a session made by `ovgrasp-studio run`")
        params = base.with_ranking(**changes)
        name = variant or "-".join(f"{k}{getattr(params, k):g}" for k in ("tau_s", "delta", "r_grip", "w_sem"))
        rank_stage, judge_stage = f"rank@{name}", f"judge@{name}"
        source = Source.from_inputs(session.manifest["inputs"])
        ctx = _context(session, params, source, progress=False)
        lines = StageLines(f"[{session.id}]", enabled=progress)
        with lines.stage(rank_stage):
            started = time.perf_counter()
            ranking = evaluation.rank_now(ctx)
            ctx.timings_ms["rank"] = round((time.perf_counter() - started) * 1e3, 3)
            with session.stage(rank_stage, params=params.ranking.to_dict()):
                ctx.files.write_ranking(rank_stage, ranking)
        if source.has_ground_truth:
            with lines.stage(judge_stage), session.stage(judge_stage, params=params.ranking.to_dict()):
                columns, verdict = evaluation.judge(ctx, ranking)
                ctx.files.write_judgement(judge_stage, columns, verdict)
        session.manifest["variants"][name] = {"params": params.ranking.to_dict(), "rank_stage": rank_stage,
                                              "judge_stage": judge_stage if source.has_ground_truth else None}
        _summarise(session)
        session.save_manifest()
        session.store.index.upsert(session.manifest)      # the variant's verdict, for the browser
        record = result_record(session, None, stage=rank_stage, judge_stage=judge_stage)
        record["variant"] = name
        record["timings_ms"] = {"rank": ctx.timings_ms["rank"]}
        record["ranking"] = ranking.table()[:10]
        return record
    finally:
        session.close()
