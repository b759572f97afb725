"""`bench sweep`: the GSR–SAR trade-off over w_sem and tau_s from cached outcomes, with its Pareto front."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.pipeline.whatif import CURVE_W_SEM
from ovgrasp_studio.ranking import RankingParams


def tau_grid(base: float, step: float = 0.05, span: float = 0.25) -> list[float]:
    return sorted({round(float(t), 4) for t in np.arange(base - span, base + span + 1e-9, step)} | {round(base, 4)})


def pareto(points: list[dict]) -> list[dict]:
    """Points no other point beats in both GSR and SAR (ties kept once)."""
    front, seen = [], set()
    for p in points:
        if any(q["gsr"] >= p["gsr"] and q["sar"] >= p["sar"] and (q["gsr"], q["sar"]) != (p["gsr"], p["sar"])
               for q in points):
            continue
        key = (p["gsr"], p["sar"])
        if key not in seen:
            seen.add(key)
            front.append(p)
    return sorted(front, key=lambda p: p["gsr"])


def sweep(engine, taus=None, w_sems=CURVE_W_SEM) -> dict:
    from ovgrasp_studio.bench.whatif import base_params

    base = base_params(engine)
    taus = list(taus) if taus is not None else tau_grid(base.tau_s)
    engine.curve_w_sem = np.asarray(w_sems, dtype=np.float64)
    engine._curve_key = None
    points = []
    for tau in taus:
        result = engine.evaluate(RankingParams(tau_s=tau, delta=base.delta, r_grip=base.r_grip, w_sem=base.w_sem))
        points += [{"tau_s": tau, "w_sem": p.w_sem, "gsr": p.gsr, "sar": p.sar, "hmean": p.hmean} for p in result.curve]
    default = engine.evaluate(base)
    best = max(points, key=lambda p: p["hmean"])
    return {"n": len(engine), "base": base.to_dict(), "taus": taus, "w_sems": [float(w) for w in w_sems],
            "points": points, "pareto": pareto(points), "best_hmean": best,
            "default": {"gsr": default.metrics.gsr, "sar": default.metrics.sar, "hmean": default.metrics.hmean}}
