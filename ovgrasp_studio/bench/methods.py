"""Table II's methods: every one a re-ranking of the same session's cached candidates, Q_geo
scores, contact distances and MuJoCo outcomes. Nothing is re-sampled or re-simulated, so the
methods differ only in how g* is chosen (a paired comparison, trial by trial).

    ours            Eq. (9): argmax Score_final over Score_sem > 0, the session's w_sem (default 0.35),
                    with the session's geometry-only fallback when the target is unknown
                    (ranking.rank_with_fallback; sessions before schema 4 have none)
    geometry-only   argmax Q_geo over every kept candidate, no semantic filter ("6-DoF GraspNet")
    cascade         hard semantic filter, then geometry ("GraspNet+CLIP"): keep the candidates whose
                    contacts lie mostly on the target (Score_sem >= CASCADE_MIN_SCORE_SEM, a binary
                    decision at the majority), then argmax Q_geo (w_sem = 0); none kept: no grasp
    cascade-any     the loosest such filter, Score_sem > 0 (Eq. 9's own feasible set), then argmax
                    Q_geo: the cascade of sessions 1-5, kept beside it for comparison
    semantics-only  Eq. (9) with w_sem = 1 (Table VI)
    no-opt          the first candidate the generator returns that passes its collision filter:
                    no Q_geo screening and no semantic ranking (Table VI's "Baseline (no opt.)")

"Kept" is the generator's collision-aware filter (Sec. III-A), part of generation, which
every method shares.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

METHODS = ("ours", "geometry-only", "cascade", "cascade-any", "semantics-only", "no-opt")
PAPER_NAMES = {"ours": "Ours", "geometry-only": "6-DoF GraspNet (geometry only)",
               "cascade": "GraspNet + CLIP (cascade, Score_sem >= 0.5)",
               "cascade-any": "cascade, Score_sem > 0 (not in the paper)",
               "semantics-only": "Semantics-only (Table VI)", "no-opt": "Baseline, no opt. (Table VI)"}
# The cascade's hard filter: a binary decision on the share of a grasp's contact points that lie
# on the target (Eq. 6), at the majority. The paper: "hard filtering strategies (e.g.
# GraspNet+CLIP) that impose binary decision boundaries" against its soft score.
CASCADE_MIN_SCORE_SEM = 0.5
# The paper's numbers (Table II; Table VI for semantics-only and no-opt), GSR / SAR / H-Mean in %;
# methods the paper has no row for are missing.
PAPER = {"ours": (86.5, 90.3, 88.4), "geometry-only": (82.4, 35.6, 49.7), "cascade": (76.8, 84.2, 80.3),
         "semantics-only": (58.6, 92.1, 71.6), "no-opt": (65.2, 42.5, 51.5)}


def resolve_methods(names) -> tuple[str, ...]:
    """Validated method names, "ours" first (the paired t-tests compare against it)."""
    if names is None:
        return METHODS
    names = [n.strip() for n in (names.split(",") if isinstance(names, str) else names) if n.strip()]
    bad = [n for n in names if n not in METHODS]
    if bad:
        import difflib

        close = difflib.get_close_matches(bad[0], METHODS, n=2)
        raise InvalidInputError(f"unknown method {bad[0]!r}" + (f"; did you mean {', '.join(close)}?" if close else ""),
                                hint=f"methods: {', '.join(METHODS)}")
    return tuple(["ours"] + [n for n in dict.fromkeys(names) if n != "ours"])


def method_ranking(live, method: str, params=None):
    """The Ranking by which ``method`` chooses g* in a LiveSession (params: the session's own)."""
    from ovgrasp_studio.ranking import rank

    params = params or live.ranking_params()
    cache, geo, scores = live.ranking_inputs()
    kept = live.files.kept()
    if method == "ours":
        return live.rank(params)             # the pipeline's own choice, fallback included
    if method == "geometry-only":
        return rank(cache, geo, replace(params, w_sem=0.0), scores, eligible=kept, require_semantic=False)
    if method in ("cascade", "cascade-any"):
        ranking = rank(cache, geo, replace(params, w_sem=0.0), scores, eligible=kept)
        if method == "cascade-any":
            return ranking
        if ranking.best is None:
            return ranking
        # the hard filter keeps a subset of the same Q_geo order (w_sem = 0), so it filters the order
        order = ranking.order[ranking.score_sem[ranking.order] >= CASCADE_MIN_SCORE_SEM]
        failure = None if len(order) else (f"the cascade's hard filter kept no candidate: none has Score_sem "
                                           f">= {CASCADE_MIN_SCORE_SEM} (best {ranking.score_sem[kept].max():.2f})")
        return replace(ranking, order=order, failure=failure)
    if method == "semantics-only":
        return rank(cache, geo, replace(params, w_sem=1.0), scores, eligible=kept)
    if method == "no-opt":     # all scores equal: the stable order is the generator's own order
        return rank(cache, np.zeros(cache.num_candidates), replace(params, w_sem=0.0), scores, eligible=kept,
                    require_semantic=False)
    resolve_methods([method])
    raise AssertionError(method)


def method_verdicts(live, methods=METHODS, ranking_changes: dict | None = None) -> dict[str, dict]:
    """{method: verdict} for one session (LiveSession.verdict: cached outcome and failure type);
    ``ranking_changes`` (tau_s, delta, r_grip, w_sem) replace the session's own ranking parameters."""
    params = live.ranking_params(**(ranking_changes or {}))
    out = {}
    for m in methods:
        v = live.verdict(method_ranking(live, m, params))
        out[m] = {"best": v["best"], "success": bool(v["success"]), "semantic_ok": bool(v["semantic_ok"]),
                  "fingers_on_part": bool(v.get("fingers_on_part")), "failure_type": v["failure_type"]}
    return out
