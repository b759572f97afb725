"""Two Q_geo weights side by side as classifiers of MuJoCo success, on the candidates of a bench
run's sessions (every candidate of a main trial is simulated): accuracy, balanced accuracy, and
how often argmax Q_geo over the kept candidates holds. Run it on a validation run only.

    .venv/bin/python benchmarks/compare_qgeo.py RUN_FOLDER [WEIGHTS]   # default data/qgeo-v2/qgeo.safetensors

Writes benchmarks/results/compare_qgeo.json.
"""
import ovgrasp_studio  # noqa: F401  (the thread policy)
import json
import sys

import numpy as np
from bench_open_vocab_generation import assess_scores
from common import RESULTS, command_line, machine_info

from ovgrasp_studio.atomic import write_json
from ovgrasp_studio.generation.checkpoint import load_qgeo
from ovgrasp_studio.bench.results import ResultsFolder
from ovgrasp_studio.pipeline.live import LiveSession
from ovgrasp_studio.simulation.table import BELOW_TABLE

folder = ResultsFolder.open(sys.argv[1], allow_partial=True)
other = sys.argv[2] if len(sys.argv) > 2 else "data/qgeo-v2/qgeo.safetensors"
models = {"shipped": load_qgeo(), other: load_qgeo(other)}
preds = {k: [] for k in models}; labels = []; top1 = {k: [] for k in models}
for r in folder.ok_records("main"):
    live = LiveSession.load(r["session"], folder.store_root)
    if live.outcomes is None: continue
    judged = np.array([o.get("detail") != BELOW_TABLE for o in live.outcomes])
    s = np.array([bool(o["success"]) for o in live.outcomes])
    kept = np.asarray(live.files.kept(), bool)
    labels.append(s[judged])
    for k, m in models.items():
        q = assess_scores(m, live)
        preds[k].append(q[judged])
        qk = np.where(kept & judged, q, -np.inf)
        top1[k].append(bool(s[int(np.argmax(qk))]) if np.isfinite(qk).any() else False)
y = np.concatenate(labels)
out = {"run": sys.argv[1], "command": command_line(), "machine": machine_info(), "n_candidates": int(len(y)), "positive_rate": float(y.mean()), "sessions": len(labels)}
for k in models:
    p = np.concatenate(preds[k]) > 0.5
    tpr = float((p & y).sum() / y.sum()); tnr = float((~p & ~y).sum() / (~y).sum())
    out[k] = {"accuracy": round(float((p == y).mean()), 4), "balanced": round((tpr + tnr) / 2, 4),
              "tpr": round(tpr, 4), "tnr": round(tnr, 4), "top1_by_qgeo_held": round(float(np.mean(top1[k])), 4)}
write_json(RESULTS / "compare_qgeo.json", out)
print(json.dumps({k: v for k, v in out.items() if k != "machine"}, indent=1))
