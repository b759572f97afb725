"""The tables from a results folder: Table II (methods per suite, intervals, paired tests,
chance), Table III (per category and asked part), Table IV (T × sampler), Fig. 2's data
(robustness), Q_geo's accuracy and the latency breakdown.

Benchmark v2's metrics (bench/judging.py judges each g* against the part the trial asked):
GSR over trials, SAR over held grasps, H-Mean of the two; SAR by the strict rule (both finger
contacts within 5 mm of the asked part) first, the paper's 2 cm rule beside it. Table II's
figures are over the trials that ask for a part; whole-object asks (any held grasp is aligned)
are reported apart, so they cannot lift SAR. Intervals: 95 % bootstrap clustered by object
instance; tests: paired sign-flip by instance (bench/stats.py). Trials that errored are in
no metric; their count is reported beside them.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.bench import stats
from ovgrasp_studio.bench.methods import LABELS, PAPER
from ovgrasp_studio.bench.suite import SUITE_NAMES

# Issue 18's targets for ours on the test split, strict SAR.
TARGETS = {"seen": {"gsr": 0.90, "sar_strict": 0.85, "hmean_strict": 0.87},
           "unseen": {"gsr": 0.80, "sar_strict": 0.60}}
TARGET_P = 0.01                     # ours must beat every other row on seen strict H-Mean at this p
PAPER_TABLE4 = {5: (45.8, 62.4, 132.5), 10: (68.2, 75.6, 268.4), 25: (85.4, 90.3, 685.2), 50: (86.8, 91.5, 1342.6),
                100: (87.2, 92.0, 2715.3)}
LATENCY_GROUPS = {"parse": ("parse",), "grounding": ("render", "segment", "score", "fuse"),
                  "generation": ("encode", "generate", "assess"), "ranking": ("rank",)}
PAPER_LATENCY = {"parse": 125.6, "grounding": 315.4, "generation": 678.5, "ranking": 84.5, "total": 1204}
WHOLE = "(whole object)"            # Table III's row name for whole-object asks


def metrics(verdicts: list[dict]) -> dict:
    """GSR, SAR by both rules and H-Mean for verdicts with "success", "strict", "paper"."""
    n = len(verdicts)
    held = sum(1 for v in verdicts if v["success"])
    strict = sum(1 for v in verdicts if v["success"] and v["strict"])
    paper = sum(1 for v in verdicts if v["success"] and v["paper"])
    gsr = held / n if n else 0.0

    def hmean(sar):
        return 2 * gsr * sar / (gsr + sar) if gsr + sar else 0.0

    sar_strict, sar_2cm = (strict / held if held else 0.0), (paper / held if held else 0.0)
    types: dict[str, int] = {}
    for v in verdicts:
        types[v["failure_type"]] = types.get(v["failure_type"], 0) + 1
    return {"n": n, "held": held, "held_strict": strict, "held_2cm": paper, "gsr": gsr, "sar_strict": sar_strict,
            "sar_2cm": sar_2cm, "hmean_strict": hmean(sar_strict), "hmean_2cm": hmean(sar_2cm),
            "failure_types": dict(sorted(types.items()))}


def record_verdict(record: dict) -> dict:
    """A trial record's own verdict (ours at the run's parameters), judged against the asked part
    (``asked``); records of benchmark v1 fall back to the session's 2 cm / on-part checks."""
    asked = record.get("asked")
    if asked is not None:
        return asked
    return {"success": bool(record.get("success")), "strict": bool(record.get("fingers_on_part")),
            "paper": bool(record.get("semantic_ok")), "failure_type": record.get("failure_type") or "no_grasp"}


def indicator(verdict: dict) -> int:
    """Per-trial outcome the paired tests compare: held by the asked-for part (strict rule)."""
    return int(bool(verdict["success"]) and bool(verdict["strict"]))


def _with_ci(rows: list[dict], m: str) -> dict:
    verdicts = [r["methods"][m] for r in rows]
    out = metrics(verdicts) | {"label": LABELS.get(m, m)}
    if verdicts:
        ci = stats.cluster_bootstrap([v["success"] for v in verdicts], [v["strict"] for v in verdicts],
                                     [r["object"] for r in rows])
        out["ci"] = {"gsr": ci["gsr"].to_dict()["ci95"], "sar_strict": ci["sar"].to_dict()["ci95"],
                     "hmean_strict": ci["hmean"].to_dict()["ci95"]}
    return out


def chance(rows: list[dict]) -> dict:
    """Chance rates: the share of every MuJoCo-held candidate of these trials' pools aligned by each rule."""
    held = sum(r["chance"]["held"] for r in rows)
    return {"held_candidates": held,
            "strict": sum(r["chance"]["strict"] for r in rows) / held if held else None,
            "2cm": sum(r["chance"]["paper"] for r in rows) / held if held else None}


def suite_table(rows: list[dict], methods) -> dict:
    """One suite's Table II: part asks in the figures, whole-object asks apart. A row whose
    trials are only partly there (the antipodal rows of a run still going) is computed, and
    paired with ours, on the trials it has; its n says how many."""
    part_rows = [r for r in rows if r["part"] is not None]
    whole = [r for r in rows if r["part"] is None]
    having = {m: [r for r in part_rows if m in r["methods"]] for m in methods}
    present = [m for m in methods if having[m]]
    out = {"n_trials": len(part_rows), "instances": len({r["object"] for r in part_rows}),
           "methods": {m: _with_ci(having[m], m) for m in present}, "p_values": {}, "tests": {},
           "chance": chance(part_rows),
           "whole_object": {m: {k: v for k, v in metrics([r["methods"][m] for r in whole if m in r["methods"]]).items()
                                if k in ("n", "held", "gsr")} for m in present if whole}}
    if "ours" in present:
        for m in present:
            if m != "ours":
                sub = having[m]
                test = stats.paired_sign_flip([indicator(r["methods"]["ours"]) for r in sub],
                                              [indicator(r["methods"][m]) for r in sub], [r["object"] for r in sub])
                out["tests"][m] = test
                out["p_values"][m] = test["p"]
    return out


def table2(rows: list[dict], methods, errors: int = 0) -> dict:
    """rows: one per main trial, {"trial", "category", "suite", "object", "part", "methods", "chance"}."""
    suites = {s: suite_table([r for r in rows if r["suite"] == s], methods)
              for s in SUITE_NAMES if any(r["suite"] == s and r["part"] is not None for r in rows)}
    out = {"suites": suites, "order": list(methods), "errors": errors,
           "rules": {"strict": f"both finger contacts within {stats.STRICT_M * 1000:g} mm of the asked part",
                     "2cm": f"both within {stats.PAPER_M * 100:g} cm (the paper's delta)"},
           "paired_test": "per trial: 1 if g* was held with both contacts on the asked part (strict), else 0; "
                          "two-sided sign-flip test clustered by object instance (bench/stats.py)",
           "paper": {"note": "the paper's Table II/VI on its own suite and its own baselines: not comparable",
                     "rows": {k: dict(zip(("gsr", "sar", "hmean"), (x / 100 for x in v))) for k, v in PAPER.items()}}}
    out["targets"] = targets(suites)
    return out


def targets(suites: dict) -> dict:
    """Issue 18's targets, met or missed by how much (only for the suites that ran)."""
    out = {}
    for s, goals in TARGETS.items():
        o = suites.get(s, {}).get("methods", {}).get("ours")
        if o is None:
            continue
        out[s] = {k: {"target": t, "value": o[k], "met": o[k] >= t, "missed_by": max(0.0, t - o[k])}
                  for k, t in goals.items()}
    seen = suites.get("seen")
    if seen and "ours" in seen["methods"]:
        o = seen["methods"]["ours"]["hmean_strict"]
        out["seen_beats_every_row"] = {
            m: {"ours_hmean": o, "other_hmean": r["hmean_strict"], "p": seen["p_values"].get(m),
                "met": o > r["hmean_strict"] and (seen["p_values"].get(m) or 1.0) < TARGET_P}
            for m, r in seen["methods"].items() if m != "ours"}
    return out


def failure_summary(m: dict) -> str:
    """Where ours loses trials, from the failure taxonomy (bench/judging.py)."""
    n = m["n"] or 1
    types = {k: v for k, v in m["failure_types"].items() if k != "success"}
    if not types:
        return "no failures"
    parts = [f"{k} {v} ({v / n:.0%})" for k, v in sorted(types.items(), key=lambda kv: -kv[1])]
    return "ours lost trials to " + ", ".join(parts) + f" of {m['n']}"


def table3(rows: list[dict], methods) -> dict:
    """Per (category, asked part): every method's figures, the row's chance rates, ours' failures."""
    keys = sorted({(r["suite"], r["category"], r["part"] or WHOLE) for r in rows})
    out = {"rows": []}
    for suite, category, part in keys:
        sub = [r for r in rows if (r["suite"], r["category"], r["part"] or WHOLE) == (suite, category, part)]
        present = [m for m in methods if any(m in r["methods"] for r in sub)]
        out["rows"].append({"suite": suite, "category": category, "part": part, "n": len(sub),
                            "chance": chance(sub),
                            "methods": {m: metrics([r["methods"][m] for r in sub if m in r["methods"]])
                                        for m in present}})
    return out


def _mean(values):
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def part_ask_metrics(records: list[dict]) -> dict:
    """A Table IV / Fig. 2 cell as Table II counts it: the figures over the trials that asked for a
    part, whole-object asks beside them (GSR only), so they cannot lift SAR."""
    whole = [record_verdict(r) for r in records if r["part"] is None]
    m = metrics([record_verdict(r) for r in records if r["part"] is not None])
    return m | {"whole_object": {"n": len(whole), "gsr": metrics(whole)["gsr"] if whole else None}}


def table4(records: list[dict]) -> dict:
    cells: dict[tuple, list] = {}
    for r in records:
        cells.setdefault((r["level"]["sampler"], r["level"]["steps"]), []).append(r)
    out = {"cells": [], "paper_ddpm": {str(t): dict(zip(("gsr", "sar", "ms"), v)) for t, v in PAPER_TABLE4.items()}}
    for (sampler, steps), recs in sorted(cells.items()):
        m = part_ask_metrics(recs)
        out["cells"].append({"sampler": sampler, "steps": steps, "n": m["n"], "gsr": m["gsr"],
                             "sar_strict": m["sar_strict"], "sar_2cm": m["sar_2cm"], "hmean_strict": m["hmean_strict"],
                             "whole_object": m["whole_object"],
                             "denoise_ms": _mean([r["timings_ms"].get("generate") for r in recs]),
                             "encode_ms": _mean([r["timings_ms"].get("encode") for r in recs])})
    return out


def robustness(visible: list[dict], density: list[dict], noise: list[dict] = ()) -> dict:
    def curve(records, key):
        groups: dict = {}
        for r in records:
            groups.setdefault(r["level"][key], []).append(r)
        rows = []
        for level, recs in sorted(groups.items(), reverse=True):
            m = part_ask_metrics(recs)
            row = {key: level, "n": m["n"], "gsr": m["gsr"], "sar_strict": m["sar_strict"], "sar_2cm": m["sar_2cm"],
                   "hmean_strict": m["hmean_strict"], "failure_types": m["failure_types"],
                   "whole_object": m["whole_object"]}
            if key == "visible_ratio":
                row["kept_fraction"] = _mean([(r.get("occlusion") or {}).get("kept", 1) /
                                              max((r.get("occlusion") or {}).get("observed", 1), 1) for r in recs])
            rows.append(row)
        return rows

    return {"visible_surface": curve(visible, "visible_ratio"), "point_density": curve(density, "n_points"),
            "depth_noise": curve(list(noise), "depth_noise_scale")}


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
    records = [r for r in records if r.get("timings_ms")]     # a trial that stopped before any stage ran has none
    keys = sorted({k for r in records for k in r["timings_ms"]})
    stage = {k: _mean([r["timings_ms"].get(k) for r in records]) for k in keys}
    median = {k: float(np.median([r["timings_ms"][k] for r in records if r["timings_ms"].get(k) is not None]))
              for k in keys if any(r["timings_ms"].get(k) is not None for r in records)}
    grouped = {g: sum(median.get(k) or 0.0 for k in ks) for g, ks in LATENCY_GROUPS.items()}
    return {"n": len(records), "stage_mean_ms": stage, "stage_median_ms": median, "grouped_median_ms": grouped,
            "grouped_total_ms": sum(grouped.values()), "paper_ms": PAPER_LATENCY,
            "note": "per-trial wall times inside the benchmark, with its workers in parallel on this machine "
                    "(so slower than a quiet single run: benchmarks/bench_latency.py measures that); "
                    "simulate is MuJoCo judging, outside the paper's breakdown"}
