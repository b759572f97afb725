"""Table II's methods. All but the antipodal rows re-rank the same session's cached candidates,
Q_geo scores, contact distances and MuJoCo outcomes; nothing is re-sampled or re-simulated, so
they differ only in how g* is chosen (a paired comparison, trial by trial). Each row is named
for what it is:

    ours                 Eq. (9): argmax Score_final over Score_sem > 0, the session's w_sem, with the
                         geometry-only fallback when the target is unknown (ranking.rank_with_fallback)
    geometry-only        ablation: argmax Q_geo over every kept candidate, no semantics (the paper's
                         "6-DoF GraspNet" row is this idea on its own generator)
    hard-filter-T        ablation: keep the candidates with Score_sem >= T (a binary decision on the
                         share of contacts on the target, Eq. 6), then argmax Q_geo; none kept: no grasp
    hard-filter-T+fallback   the same, but with none kept it falls back to the best Q_geo grasp
                         (the paper's "GraspNet + CLIP" is a cascade of this kind)
    semantics-only       ablation: Eq. (9) with w_sem = 1 (Table VI)
    no-opt               ablation: the first candidate the generator returns that passes its collision
                         filter: no Q_geo screening, no semantic ranking (Table VI's "no opt.")
    antipodal+qgeo       another GENERATOR: the classical antipodal sampler on the observed cloud
                         (generation/antipodal_cloud.py), argmax Q_geo; its own sessions (trial kind
                         "antipodal", paired with the main trial: same object, instruction and seed)
    antipodal+ours       the antipodal sampler's candidates ranked by the same Eq. (5)-(9) as ours

"Kept" is the generator's collision-aware filter (Sec. III-A), part of generation, which every
method shares. The paper's own numbers are printed apart, as the paper's (its suite is not ours).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

HARD_FILTER_THRESHOLDS = (0.25, 0.5, 0.75)
HARD_FILTERS = tuple(f"hard-filter-{t:g}{f}" for t in HARD_FILTER_THRESHOLDS for f in ("", "+fallback"))
ANTIPODAL_METHODS = ("antipodal+qgeo", "antipodal+ours")
METHODS = ("ours", "geometry-only", *HARD_FILTERS, "semantics-only", "no-opt", *ANTIPODAL_METHODS)
LABELS = {"ours": "Ours (Eq. 9, geometry-only fallback)", "geometry-only": "geometry-only ablation (w_sem = 0)",
          **{m: f"hard-filter ablation, Score_sem >= {m.split('-')[2].split('+')[0]}"
             + (", else best Q_geo" if m.endswith("+fallback") else ", else no grasp") for m in HARD_FILTERS},
          "semantics-only": "semantics-only ablation (w_sem = 1)", "no-opt": "no-opt ablation (first kept candidate)",
          "antipodal+qgeo": "antipodal generator, ranked by Q_geo", "antipodal+ours": "antipodal generator, ranked by Eq. 9"}
# The paper's own numbers (its Table II; Table VI for semantics-only and no-opt), GSR / SAR / H-Mean in %,
# on its own suite: printed in a separate table, never beside ours as if comparable.
PAPER = {"Ours": (86.5, 90.3, 88.4), "6-DoF GraspNet": (82.4, 35.6, 49.7), "GraspNet + CLIP": (76.8, 84.2, 80.3),
         "Semantics-only (Table VI)": (58.6, 92.1, 71.6), "Baseline, no opt. (Table VI)": (65.2, 42.5, 51.5)}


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


NO_CANDIDATES = object()     # stands for an antipodal trial whose sampler found no contact pair


def session_method(method: str) -> str:
    """The method whose choice a row makes in its own session (antipodal rows: in the antipodal session)."""
    return {"antipodal+qgeo": "geometry-only", "antipodal+ours": "ours"}.get(method, method)


def method_ranking(live, method: str, params=None):
    """The Ranking by which ``method`` chooses g* in a LiveSession (params: the session's own);
    an antipodal row's live session is the antipodal trial's."""
    from ovgrasp_studio.ranking import rank

    method = session_method(method)
    params = params or live.ranking_params()
    cache, geo, scores = live.ranking_inputs()
    kept = live.files.kept()
    if method == "ours":
        return live.rank(params)             # the pipeline's own choice, fallback included
    if method == "geometry-only":
        return rank(cache, geo, replace(params, w_sem=0.0), scores, eligible=kept, require_semantic=False)
    if method in HARD_FILTERS:
        threshold = float(method.split("-")[2].split("+")[0])
        ranking = rank(cache, geo, replace(params, w_sem=0.0), scores, eligible=kept, require_semantic=False)
        # the hard filter keeps a subset of the same Q_geo order (w_sem = 0), so it filters the order
        order = ranking.order[ranking.score_sem[ranking.order] >= threshold]
        if len(order):
            return replace(ranking, order=order)
        if method.endswith("+fallback"):
            return replace(ranking, mode="geometry_only",
                           note=f"no candidate has Score_sem >= {threshold:g}: the best Q_geo grasp instead")
        best = float(ranking.score_sem[kept].max()) if kept.any() else 0.0
        return replace(ranking, order=order, failure=f"the hard filter kept no candidate: none has Score_sem "
                                                     f">= {threshold:g} (best {best:.2f})")
    if method == "semantics-only":
        return rank(cache, geo, replace(params, w_sem=1.0), scores, eligible=kept)
    if method == "no-opt":     # all scores equal: the stable order is the generator's own order
        return rank(cache, np.zeros(cache.num_candidates), replace(params, w_sem=0.0), scores, eligible=kept,
                    require_semantic=False)
    resolve_methods([method])
    raise AssertionError(method)


def method_verdicts(live, part: str | None, methods=METHODS, ranking_changes: dict | None = None,
                    antipodal=None, judge=None, meant: dict | None = None) -> dict[str, dict]:
    """{method: verdict} for one trial, judged against the ASKED part (bench.judging);
    ``antipodal``: the LiveSession of the paired antipodal trial (None: its rows are skipped;
    NO_CANDIDATES: the antipodal sampler found no contact pair, so its rows give no grasp);
    ``ranking_changes`` (tau_s, delta, r_grip, w_sem) replace the sessions' own ranking parameters;
    ``judge``: ``live``'s AskJudge when the caller has it already; ``meant``: a scene trial's ask
    (Trial.meant)."""
    from ovgrasp_studio.bench.judging import AskJudge

    judges = {id(live): judge or AskJudge.of(live, part, meant)}
    if antipodal is not None and antipodal is not NO_CANDIDATES:
        judges[id(antipodal)] = AskJudge.of(antipodal, part, meant)
    out = {}
    for m in methods:
        session = antipodal if m in ANTIPODAL_METHODS else live
        if session is None:
            continue
        if session is NO_CANDIDATES:
            out[m] = AskJudge.no_grasp()
            continue
        ranking = method_ranking(session, m, session.ranking_params(**(ranking_changes or {})))
        out[m] = judges[id(session)].verdict(ranking.best, ranking.mode)
    return out
