"""The paper's tables from a results folder: Table II (methods, paired t-tests), Table III
(per category), Table IV (T × sampler), Fig. 2's data (robustness), Q_geo's accuracy and
the latency breakdown. Metrics are BatchMetrics' (Sec. IV-B): GSR over trials, SAR over
physically successful grasps (both finger contacts within 2 cm of the target part's surface,
pipeline/alignment.py), H-Mean of the two; ``sar_fingers_on_part`` is SAR by the stricter rule
(both contacts on the part's faces). Trials that errored are not in any metric;
their count is reported beside it.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.bench.methods import PAPER, PAPER_NAMES
from ovgrasp_studio.pipeline.live import BatchMetrics

# Issue 7's targets for ours on this suite (the paper: 86.5 / 90.3 / 88.4).
TARGETS = {"gsr": 0.90, "sar": 0.92, "hmean": 0.91}
PAPER_TABLE4 = {5: (45.8, 62.4, 132.5), 10: (68.2, 75.6, 268.4), 25: (85.4, 90.3, 685.2), 50: (86.8, 91.5, 1342.6),
                100: (87.2, 92.0, 2715.3)}
LATENCY_GROUPS = {"parse": ("parse",), "grounding": ("render", "segment", "score", "fuse"),
                  "generation": ("encode", "generate", "assess"), "ranking": ("rank",)}
PAPER_LATENCY = {"parse": 125.6, "grounding": 315.4, "generation": 678.5, "ranking": 84.5, "total": 1204}


def metrics(verdicts: list[dict]) -> dict:
    m = BatchMetrics.from_verdicts(verdicts).to_dict()
    m["held"] = sum(1 for v in verdicts if v["success"])
    m["held_on_part"] = sum(1 for v in verdicts if v["success"] and v["semantic_ok"])
    # the strict reading beside the paper's: both finger contacts on faces of the asked-for part
    strict = sum(1 for v in verdicts if v["success"] and v.get("fingers_on_part"))
    m["sar_fingers_on_part"] = strict / m["held"] if m["held"] else 0.0
    return m


def record_verdict(record: dict) -> dict:
    """The pipeline's own verdict (ours at the run's parameters) from a trial record."""
    return {"success": bool(record.get("success")), "semantic_ok": bool(record.get("semantic_ok")),
            "fingers_on_part": bool(record.get("fingers_on_part")), "failure_type": record.get("failure_type") or "grounding_miss"}


def indicator(verdict: dict) -> int:
    """Per-trial outcome the t-tests pair: held by the asked-for part."""
    return int(bool(verdict["success"]) and bool(verdict["semantic_ok"]))


def paired_t(ours: list[int], other: list[int]) -> dict:
    from scipy.stats import ttest_rel

    a, b = np.asarray(ours, float), np.asarray(other, float)
    out = {"n": int(len(a)), "mean_diff": float(np.mean(a - b)) if len(a) else None}
    if len(a) < 2:
        return out | {"p": None, "t": None, "note": "fewer than 2 paired trials"}
    if np.all(a - b == a[0] - b[0]):
        return out | {"p": None, "t": None, "note": "the differences are constant (often: identical choices)"}
    res = ttest_rel(a, b)
    return out | {"p": float(res.pvalue), "t": float(res.statistic), "note": None}


def table2(rows: list[dict], methods, errors: int = 0) -> dict:
    """rows: one per main trial, {"trial", "category", "methods": {m: verdict}}."""
    out = {"methods": {}, "order": list(methods), "p_values": {}, "t_tests": {}, "errors": errors, "paper": {},
           "t_test_outcome": "per trial: 1 if g* was held by the asked-for part, else 0 (scipy.stats.ttest_rel)"}
    for m in methods:
        out["methods"][m] = metrics([r["methods"][m] for r in rows])
        out["methods"][m]["label"] = PAPER_NAMES[m]
        out["paper"][m] = dict(zip(("gsr", "sar", "hmean"), (x / 100 for x in PAPER[m]))) if m in PAPER else None
    ours = [indicator(r["methods"]["ours"]) for r in rows]
    for m in methods:
        if m != "ours":
            test = paired_t(ours, [indicator(r["methods"][m]) for r in rows])
            out["t_tests"][m] = test
            out["p_values"][m] = test["p"]
    o = out["methods"]["ours"]
    out["targets"] = {k: {"target": t, "value": o[k], "met": o[k] >= t, "missed_by": max(0.0, t - o[k])}
                      for k, t in TARGETS.items()}
    pattern = {}
    if "geometry-only" in out["methods"]:
        pattern["geometry-only has lower SAR than ours"] = out["methods"]["geometry-only"]["sar"] < o["sar"]
    if "cascade" in out["methods"]:
        pattern["cascade has lower GSR than ours"] = out["methods"]["cascade"]["gsr"] < o["gsr"]
    out["pattern"] = pattern
    out["why"] = failure_summary(o)
    return out


def failure_summary(m: dict) -> str:
    """Where ours loses trials, from the failure taxonomy (pipeline.evaluation)."""
    n = m["n"] or 1
    types = {k: v for k, v in m["failure_types"].items() if k != "success"}
    if not types:
        return "no failures"
    parts = [f"{k} {v} ({v / n:.0%})" for k, v in sorted(types.items(), key=lambda kv: -kv[1])]
    return "ours lost trials to " + ", ".join(parts) + f" of {m['n']}"


def table3(rows: list[dict], methods) -> dict:
    cats = sorted({r["category"] for r in rows})
    out = {"categories": {}}
    for c in cats:
        sub = [r for r in rows if r["category"] == c]
        out["categories"][c] = {m: metrics([r["methods"][m] for r in sub]) for m in methods}
    out["average"] = {m: metrics([r["methods"][m] for r in rows]) for m in methods}
    return out


def _mean(values):
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def table4(records: list[dict]) -> dict:
    cells: dict[tuple, list] = {}
    for r in records:
        cells.setdefault((r["level"]["sampler"], r["level"]["steps"]), []).append(r)
    out = {"cells": [], "paper_ddpm": {str(t): dict(zip(("gsr", "sar", "ms"), v)) for t, v in PAPER_TABLE4.items()}}
    for (sampler, steps), recs in sorted(cells.items()):
        m = metrics([record_verdict(r) for r in recs])
        out["cells"].append({"sampler": sampler, "steps": steps, "n": m["n"], "gsr": m["gsr"], "sar": m["sar"],
                             "hmean": m["hmean"],
                             "denoise_ms": _mean([r["timings_ms"].get("generate") for r in recs]),
                             "encode_ms": _mean([r["timings_ms"].get("encode") for r in recs])})
    return out


def robustness(visible: list[dict], density: list[dict]) -> dict:
    def curve(records, key):
        groups: dict = {}
        for r in records:
            groups.setdefault(r["level"][key], []).append(r)
        rows = []
        for level, recs in sorted(groups.items(), reverse=True):
            m = metrics([record_verdict(r) for r in recs])
            row = {key: level, "n": m["n"], "gsr": m["gsr"], "sar": m["sar"], "hmean": m["hmean"],
                   "failure_types": m["failure_types"]}
            if key == "visible_ratio":
                row["kept_fraction"] = _mean([(r.get("occlusion") or {}).get("kept", 1) /
                                              max((r.get("occlusion") or {}).get("observed", 1), 1) for r in recs])
            rows.append(row)
        return rows

    return {"visible_surface": curve(visible, "visible_ratio"), "point_density": curve(density, "n_points")}


def qgeo_accuracy(q: np.ndarray, success: np.ndarray, threshold: float = 0.5) -> dict:
    """Q_geo as a classifier of MuJoCo success on the generated candidates (Sec. IV-K.2)."""
    ok = np.isfinite(q)
    q, success = q[ok], success[ok].astype(bool)
    if not len(q):
        return {"n": 0, "accuracy": None}
    pred = q > threshold
    pos, neg = success.sum(), (~success).sum()
    tpr = float((pred & success).sum() / pos) if pos else None
    tnr = float((~pred & ~success).sum() / neg) if neg else None
    return {"n": int(len(q)), "threshold": threshold, "accuracy": float(np.mean(pred == success)),
            "balanced_accuracy": None if tpr is None or tnr is None else (tpr + tnr) / 2,
            "true_positive_rate": tpr, "true_negative_rate": tnr, "positive_rate": float(success.mean()),
            "paper_accuracy": 0.8356}


def latency(records: list[dict]) -> dict:
    keys = sorted({k for r in records for k in r.get("timings_ms", {})})
    stage = {k: _mean([r["timings_ms"].get(k) for r in records]) for k in keys}
    median = {k: float(np.median([r["timings_ms"][k] for r in records if r["timings_ms"].get(k) is not None]))
              for k in keys if any(r["timings_ms"].get(k) is not None for r in records)}
    grouped = {g: sum(median.get(k) or 0.0 for k in ks) for g, ks in LATENCY_GROUPS.items()}
    return {"n": len(records), "stage_mean_ms": stage, "stage_median_ms": median, "grouped_median_ms": grouped,
            "grouped_total_ms": sum(grouped.values()), "paper_ms": PAPER_LATENCY,
            "note": "per-trial wall times inside the benchmark, with its workers in parallel on this machine "
                    "(so slower than a quiet single run: benchmarks/bench_latency.py measures that); "
                    "simulate is MuJoCo judging, outside the paper's breakdown"}
