"""What a session tells the store's index about itself (``manifest["index_summary"]``): the
asked part, the candidate count, and per parameter set ("as run" and each named variant) g*,
its scores and its verdict in the studio's words. The studio's browser sorts, filters and pages
1000+ sessions on these in SQL and loads a session only when its row is shown.

Written when a run finishes (run, resume, so a mask correction's re-run too, and rerank) from
the files the run wrote; ``refresh`` recomputes it from a session's caches (as the studio
judges it), for sessions finished before the summary existed or whose cached outcomes changed.
"""

from __future__ import annotations

from ovgrasp_studio.pipeline.files import StageFiles
from ovgrasp_studio.pipeline.wording import verdict_words
from ovgrasp_studio.session import Session, SessionStore
from ovgrasp_studio.session.index import AS_RUN

KEY = "index_summary"


def verdict_entry(verdict: dict, scores: dict, params: dict, part: str | None) -> dict:
    """One parameter set's row: ``verdict`` as evaluation/LiveSession make it, ``scores`` g*'s
    score_final/sem/geo and the |P_target| (target_size), ``params`` the RankingParams dict."""
    best = verdict.get("best")
    chosen = best is not None
    return {"best": best, "failure_type": verdict.get("failure_type") or "unjudged",
            "held": verdict.get("success") if chosen else None,
            "on_part": verdict.get("semantic_ok") if chosen else None,
            "strict": verdict.get("fingers_on_part") if chosen else None,
            "words": verdict_words(verdict, part),
            **{k: (scores.get(k) if chosen else None) for k in ("score_final", "score_sem", "score_geo")},
            "target_size": scores.get("target_size"),
            **{k: params.get(k) for k in ("tau_s", "delta", "r_grip", "w_sem")}}


def _parameter_sets(manifest: dict) -> list[tuple[str, str, str | None]]:
    variants = manifest.get("variants") or {}
    return [(AS_RUN, "rank", "judge")] + [(name, v.get("rank_stage") or f"rank@{name}", v.get("judge_stage"))
                                          for name, v in sorted(variants.items())]


def from_files(session: Session) -> dict:
    """The summary of a session from its rank and judge records, as the run wrote them."""
    files = StageFiles(session)
    target = files.target(required=False) or {}
    part = target.get("part")
    verdicts = {}
    for name, rank_stage, judge_stage in _parameter_sets(session.manifest):
        if session.stage_status(rank_stage) != "complete":
            continue
        best = files.best(rank_stage)
        judged = judge_stage and session.stage_status(judge_stage) == "complete"
        verdict = files.verdict(judge_stage) if judged else None
        if verdict is None:        # a sensor cloud: nothing to judge against
            verdict = {"best": best.get("best"), "failure_type": "unjudged", "success": None,
                       "reason": best.get("failure") if best.get("best") is None else "not simulated"}
        verdicts[name] = verdict_entry(verdict, best, best.get("params") or {}, part)
    candidates = files.poses().shape[0] if session.stage_status("generate") == "complete" else None
    return {"part": part, "candidates": candidates, "verdicts": verdicts}


def from_live(live) -> dict:
    """The same from a LiveSession: every parameter set re-ranked and judged from the caches."""
    part = live.target_part
    verdicts = {}
    for name, _rank, _judge in _parameter_sets(live.session.manifest):
        variant = (live.session.manifest.get("variants") or {}).get(name)
        params = live.params.ranking if name == AS_RUN else live.ranking_params(**variant["params"])
        ranking = live.rank(params)
        verdict = live.verdict(ranking)
        best = ranking.best
        scores = {"target_size": int(ranking.target_size)} | ({} if best is None else {
            k: float(getattr(ranking, k)[best]) for k in ("score_final", "score_sem", "score_geo")})
        verdicts[name] = verdict_entry(verdict, scores, params.to_dict(), part)
    return {"part": part, "candidates": int(len(live.files.poses())), "verdicts": verdicts}


def store_summary(session: Session, summary: dict) -> None:
    """Put the summary in the manifest (the caller holds the write lock) and the index."""
    session.manifest[KEY] = summary
    session.save_manifest()
    session.store.index.upsert(session.manifest)


def refresh(session_ids, store_root=None) -> list[str]:
    """Recompute the summary of each complete pipeline session from its caches; returns the ids
    refreshed (a session another process is writing, or not complete, is left as it is)."""
    from ovgrasp_studio.errors import OvgraspError
    from ovgrasp_studio.pipeline.live import LiveSession

    store = SessionStore(store_root)
    done = []
    for sid in [session_ids] if isinstance(session_ids, str) else list(session_ids):
        try:
            summary = from_live(LiveSession.load(sid, store.root))
            with store.open(sid, write=True) as session:
                store_summary(session, summary)
        except OvgraspError:
            continue
        done.append(sid)
    return done
