"""Grasp generation on seen and held-out categories: the shipped generator and Q_geo, zero-shot.

    .venv/bin/python benchmarks/bench_open_vocab_generation.py --split test [--per-category 2]

Every run is the real pipeline (run_pipeline: the method's observation and segmentation, K = 100
candidates, the collision filter, Q_geo, every candidate judged in MuJoCo under the current trial
protocol). Per object: raw success (the held share of all K candidates) and top-1 (the candidate
with the best Q_geo among those the filter kept: held or not). Suites: ``seen`` (categories the
weights may train on: Q_geo and the generator's first 6000 steps saw 10 of them, grasps-v1, the
generator's last 1500 all 24, grasps-v2),
``unseen`` (objects/splits.py's held-out categories). Writes the ``generation`` key of
benchmarks/results/open_vocab.json (``generation_val`` for --split val; ``--key`` another).
A candidate is validated with ``--generator`` / ``--qgeo`` (weights instead of the shipped ones);
``--also-qgeo`` re-ranks the same judged candidates by other Q_geo weights, and ``--store`` keeps
the sessions for benchmarks/rescore_qgeo.py.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import contextlib
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_observations import judged_candidates  # noqa: E402
from bench_open_vocab_grounding import pick_instances  # noqa: E402
from common import RESULTS, command_line, machine_info, merge_json  # noqa: E402

# the grasps-v1 categories (``seen_trained``): all that Q_geo and most of the generator's steps saw
TRAINED_ON = ("bottle", "bowl", "box", "mug", "hammer", "scissors", "tshape", "pan", "spatula", "knife")


def assess_scores(qgeo, live) -> np.ndarray:
    """Q_geo of a session's K candidates under ``qgeo``: the assess stage's own call (pipeline/geometric.py)."""
    from ovgrasp_studio.generation.qgeo import score_grasps

    return score_grasps(qgeo, live.files.cloud().points, live.files.poses(), seed=live.params.seed)


def top1_by(qgeos: dict, store: str, session_id: str, held: np.ndarray, kept: np.ndarray) -> dict[str, bool]:
    """For each of ``qgeos`` (name -> weights), whether its argmax over the kept candidates held:
    the same candidates and MuJoCo outcomes, re-ranked (the session is read once)."""
    from ovgrasp_studio.pipeline.live import LiveSession

    live = LiveSession.load(session_id, store)
    out = {}
    for name, qgeo in qgeos.items():
        q = assess_scores(qgeo, live)
        out[name] = bool(kept.any() and held[np.flatnonzero(kept)[np.argmax(q[kept])]])
    return out


def measure(name: str, models, store: str, also_qgeo: dict) -> dict:
    from ovgrasp_studio.grounding.vocabulary import VOCABULARY
    from ovgrasp_studio.pipeline.params import PipelineParams
    from ovgrasp_studio.pipeline.run import run_pipeline
    from ovgrasp_studio.pipeline.source import Source

    category = name.split("/")[0]
    instruction = f"pick up the {VOCABULARY[category]['display']}"
    result = run_pipeline(Source.library(name), instruction, PipelineParams(record_rollouts=0), store_root=store,
                          progress=False, models=models, keep_sam_embeddings=False)
    outcomes, held, kept, top1 = judged_candidates(store, result["session"])
    reasons: dict[str, int] = {}
    for o in outcomes:
        if not o["success"]:
            reasons[o["reason"]] = reasons.get(o["reason"], 0) + 1
    row = {"object": name, "category": category, "raw_success": round(float(held.mean()), 4),
           "top1_held": bool(top1 is not None and held[top1]), "kept": int(kept.sum()), "failure_reasons": reasons}
    if also_qgeo:
        row["top1_held_by"] = top1_by(also_qgeo, store, result["session"], held, kept)
    return row


def summarise(rows: list[dict]) -> dict:
    if not rows:
        return {"n": 0}
    cats = sorted({r["category"] for r in rows})
    return {"raw_success": round(float(np.mean([r["raw_success"] for r in rows])), 4),
            "top1": round(float(np.mean([r["top1_held"] for r in rows])), 4), "n": len(rows),
            **({"top1_by": {k: round(float(np.mean([r["top1_held_by"][k] for r in rows])), 4)
                            for k in rows[0]["top1_held_by"]}} if "top1_held_by" in rows[0] else {}),
            "by_category": {c: {"raw_success": round(float(np.mean([r["raw_success"] for r in rows if r["category"] == c])), 3),
                                "top1": round(float(np.mean([r["top1_held"] for r in rows if r["category"] == c])), 3)}
                            for c in cats}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--split", choices=("val", "test"), default="val")
    ap.add_argument("--per-category", type=int, default=2)
    ap.add_argument("--categories", default=None, help="comma-separated (default: every library category)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--generator", default=None, help="generator weights to measure instead of the shipped ones")
    ap.add_argument("--qgeo", default=None, help="Q_geo weights to measure instead of the shipped ones")
    ap.add_argument("--also-qgeo", action="append", default=[],
                    help="Q_geo weights whose top-1 is reported beside (same candidates and outcomes, re-ranked); repeatable")
    ap.add_argument("--store", default=None, help="keep the sessions in this store (default: a temporary one)")
    ap.add_argument("--key", default=None, help="the results key (default: generation, or generation_val for --split val)")
    args = ap.parse_args()
    import torch

    from ovgrasp_studio.generation.checkpoint import load_qgeo
    from ovgrasp_studio.objects.library import categories
    from ovgrasp_studio.objects.splits import is_heldout
    from ovgrasp_studio.pipeline.models import ModelRegistry
    from ovgrasp_studio.simulation.params import TRIAL_PROTOCOL

    torch.set_num_threads(args.threads)
    cats = args.categories.split(",") if args.categories else list(categories())
    names = [n for c in cats for n in pick_instances(c, args.split, args.per_category)]
    models = ModelRegistry(generator=args.generator, qgeo=args.qgeo)
    also_qgeo = {path: load_qgeo(path) for path in args.also_qgeo}
    rows: dict[str, list[dict]] = {"seen_trained": [], "seen_new": [], "unseen": []}
    started = time.perf_counter()
    with (contextlib.nullcontext(args.store) if args.store else
          tempfile.TemporaryDirectory(prefix="ovgrasp-open-vocab-gen-")) as store:
        for i, name in enumerate(names):
            c = name.split("/")[0]
            suite = "unseen" if is_heldout(c) else ("seen_trained" if c in TRAINED_ON else "seen_new")
            row = measure(name, models, store, also_qgeo)
            rows[suite].append(row)
            also = "".join(f"; {'held' if ok else 'failed'} by {k}" for k, ok in row.get("top1_held_by", {}).items())
            print(f"[{i + 1}/{len(names)}] {name} ({suite}): raw {row['raw_success']:.2f}, top-1 "
                  f"{'held' if row['top1_held'] else 'failed'}{also}", flush=True)
    seen = rows["seen_trained"] + rows["seen_new"]
    result = {"split": args.split, "per_category": args.per_category, "trial_protocol_version": TRIAL_PROTOCOL,
              "weights": {"generator": args.generator or "shipped", "qgeo": args.qgeo or "shipped",
                          "also_qgeo": args.also_qgeo},
              "seen": summarise(seen), "seen_trained_categories": summarise(rows["seen_trained"]),
              "seen_new_categories": summarise(rows["seen_new"]), "unseen": summarise(rows["unseen"]),
              "rows": rows, "minutes": round((time.perf_counter() - started) / 60, 1),
              "command": command_line(), "machine": machine_info()}
    key = args.key or ("generation" if args.split == "test" else "generation_val")
    merge_json(RESULTS / "open_vocab.json", {key: result})
    for suite in ("seen", "seen_trained_categories", "seen_new_categories", "unseen"):
        s = result[suite]
        if s.get("n"):
            also = "".join(f", top-1 by {k} {100 * v:.1f} %" for k, v in s.get("top1_by", {}).items())
            print(f"{suite}: raw {100 * s['raw_success']:.1f} %, top-1 {100 * s['top1']:.1f} %{also} (n {s['n']})")


if __name__ == "__main__":
    main()
