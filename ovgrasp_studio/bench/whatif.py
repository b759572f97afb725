"""What-ifs over a finished run, from cached outcomes: the studio's BatchEngine
(pipeline/whatif.py) over the run's main trials; no re-sampling, no re-simulation.

The benchmark's engines judge against the part each trial ASKED for by the strict rule
(bench/judging.py), not the session's own 2 cm check of the part the parser read, so SAR in a
what-if or a sweep is Table II's strict SAR and the sweep's choice is made on that figure; and,
as Table II, they re-score the trials that ask for a part (a whole-object ask is aligned
whenever it holds, so it would only dilute SAR).

``time_whatif`` measures re-scoring 1000 trials. A run with fewer trials is replicated to
1000 for the timing: each replica shares its session's read-only arrays but has its own
contact and target caches, so every replica does the full work of a distinct trial (the
record says how many distinct sessions there were).
"""

from __future__ import annotations

import time

import numpy as np

from ovgrasp_studio.errors import InvalidInputError


def load_engine(folder, progress: bool = False):
    from ovgrasp_studio.bench.judging import AskJudge
    from ovgrasp_studio.pipeline.live import LiveSession
    from ovgrasp_studio.pipeline.whatif import BatchEngine, SessionEngine

    # trials that stopped before any candidate (no table found) have no session to re-rank: they
    # give no grasp at every setting, and are left out of what-ifs and sweeps (run.py counts them)
    records = [r for r in folder.ok_records("main") if r["part"] is not None and r["session"] is not None]
    if not records:
        raise InvalidInputError(f"{folder.path} has no finished main trials to re-score",
                                hint="run (or resume) it first: ovgrasp-studio bench run --out ...")
    from ovgrasp_studio.progress import bar as progress_bar

    with progress_bar(len(records), "loading sessions", unit="session", enabled=progress) as bar:
        engines = []
        for r in records:
            engine = SessionEngine(LiveSession.load(r["session"], folder.store_root))
            if engine.judged:
                engine.semantic = AskJudge.of(engine.live, r["part"], r.get("meant")).aligned["strict"]
            engines.append(engine)
            bar.update(1)
    return BatchEngine(engines)


def base_params(engine, **changes):
    return engine.engines[0].live.ranking_params(**{k: v for k, v in changes.items() if v is not None})


def whatif(engine, **changes) -> dict:
    params = base_params(engine, **changes)
    started = time.perf_counter()
    result = engine.evaluate(params)
    ms = (time.perf_counter() - started) * 1e3
    per_cat: dict[str, list] = {}
    for v in result.verdicts:
        per_cat.setdefault(v["category"], []).append(v)
    from ovgrasp_studio.pipeline.live import BatchMetrics

    return {"params": params.to_dict(), "metrics": result.metrics.to_dict(), "ms": round(ms, 3),
            "sar_rule": "strict, against the asked part (bench/judging.py)",
            "categories": {c: BatchMetrics.from_verdicts(vs).to_dict() for c, vs in sorted(per_cat.items())},
            "curve": [p.__dict__ for p in result.curve]}


def time_whatif(engine, n: int = 1000, moves=None) -> dict:
    """Milliseconds to re-score n trials for each of a sequence of parameter moves (each knob
    changes at least once, r_grip on and off the slider grid, so contacts are rebuilt)."""
    from ovgrasp_studio.pipeline.whatif import BatchEngine

    distinct = len(engine.engines)
    batch = BatchEngine([engine.engines[i % distinct].replica() for i in range(n)])
    base = base_params(engine)
    moves = moves or [dict(), dict(w_sem=0.7), dict(tau_s=round(base.tau_s - 0.05, 4)), dict(delta=0.03),
                      dict(r_grip=0.04), dict(r_grip=0.0455, w_sem=0.3),
                      dict(tau_s=round(base.tau_s + 0.05, 4), delta=0.015)]
    times = []
    for move in moves:
        params = base_params(engine, **move)
        started = time.perf_counter()
        result = batch.evaluate(params)
        times.append((time.perf_counter() - started) * 1e3)
        assert result.metrics.n == n
    return {"whatif_ms_1000" if n == 1000 else f"whatif_ms_{n}": round(float(max(times)), 2),
            "median_ms": round(float(np.median(times)), 2), "per_move_ms": [round(t, 2) for t in times],
            "moves": moves, "trials": n, "distinct_sessions": distinct, "replicated": n > distinct,
            "includes": "Eq. (5)-(9) for every trial, g*, its cached verdict, BatchMetrics, and the 21-point "
                        "GSR-SAR curve over w_sem (the first move also builds every replica's caches)"}
