"""Every figure before and after the honest observation, on the validation instances (020-039).

    .venv/bin/python benchmarks/bench_observations.py [--per-category 2] [--threads 1]

The real pipeline (run_pipeline: every stage, MuJoCo included, shipped weights) on each
validation object, under three observation protocols, side by side on the same objects and
seeds:

    oracle   part-coded tints, the renderer's exact depth (every session before this change)
    colours  label-free materials (perception/materials.py), exact depth
    sensor   label-free materials and the depth sensor model (perception/depth_noise.py) with
             its outlier filter (perception/outliers.py): today's default

Per protocol: grounding part IoU of P_target against the asked part (tau_s the scorer's),
grounding failures, the held share of all K candidates (raw), the top-1 by Q_geo among kept
candidates (held or not), and the run's own g* (held; on the part by the strict rule).
Quality figures only (speed is load-dependent and measured elsewhere), so this may run beside
other work. Writes benchmarks/results/observations.json and observations.md.

The pipeline's runs here go through the segment_scene stage (the method cuts the object out of
the scene cloud and fits the table; since #16 item 3); the segmentation's own figures are
benchmarks/bench_segmentation.py's (the ``segmentation`` key of the same file). Not yet measured
here (issue 16, open): the stricter trial.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, command_line, machine_info, merge_json  # noqa: E402

from ovgrasp_studio.atomic import write_text  # noqa: E402
from ovgrasp_studio.bench.suite import INSTRUCTIONS  # noqa: E402
from ovgrasp_studio.objects.library import list_objects  # noqa: E402
from ovgrasp_studio.pipeline.models import ModelRegistry  # noqa: E402
from ovgrasp_studio.pipeline.params import PipelineParams  # noqa: E402
from ovgrasp_studio.pipeline.run import run_pipeline  # noqa: E402
from ovgrasp_studio.pipeline.source import Source  # noqa: E402
from ovgrasp_studio.session import SessionStore  # noqa: E402
from ovgrasp_studio.simulation.params import TRIAL_PROTOCOL  # noqa: E402

PROTOCOLS = {"oracle": {"appearance": "oracle_tints", "clean_depth": True},
             "colours": {"appearance": "materials", "clean_depth": True},
             "sensor": {"appearance": "materials", "clean_depth": False}}
VALIDATION = range(20, 40)


def validation_objects(per_category: int) -> list[str]:
    names = []
    for category in INSTRUCTIONS:
        pool = sorted(i.name for i in list_objects(category=category)
                      if i.name.split("/")[1].isdigit() and int(i.name.split("/")[1]) in VALIDATION)
        names += pool[:per_category]
    return names


def judged_candidates(store: str, session_id: str) -> tuple[list[dict], np.ndarray, np.ndarray, int | None]:
    """A finished run's MuJoCo outcomes, which of its K candidates held, which the collision
    filter kept, and the top-1 by Q_geo among the kept (None when it kept none)."""
    with SessionStore(store).open(session_id) as session:
        outcomes = session.load_json("simulate", "outcomes")
        q_geo = session.load_array("assess", "q_geo")
        kept = session.load_npz("generate", "trajectory")["kept"].astype(bool)
    held = np.array([o["success"] for o in outcomes])
    top1 = int(np.flatnonzero(kept)[np.argmax(q_geo[kept])]) if kept.any() else None
    return outcomes, held, kept, top1


def measure(name: str, protocol: dict, models: ModelRegistry, store: str) -> dict:
    category = name.split("/")[0]
    part, instruction = INSTRUCTIONS[category]
    params = PipelineParams(record_rollouts=0, **protocol)
    result = run_pipeline(Source.library(name), instruction, params, store_root=store, progress=False,
                          models=models, keep_sam_embeddings=False)
    _, held, _, top1 = judged_candidates(store, result["session"])
    grounding = result["grounding"] or {}
    best = result["best"]
    return {"object": name, "category": category, "part": part,
            "part_iou": float(grounding.get("iou", 0.0)), "grounding_ok": bool(grounding.get("ok", False)),
            "raw_success": float(held.mean()), "top1_qgeo_success": bool(top1 is not None and held[top1]),
            "g_star_held": bool(best is not None and best["outcome"]["success"]),
            "g_star_on_part": bool(best is not None and best["outcome"]["success"]
                                   and best["outcome"].get("fingers_on_part")),
            "failure_type": result["failure_type"]}


def summary(rows: list[dict]) -> dict:
    mean = lambda key: round(float(np.mean([r[key] for r in rows])), 4)  # noqa: E731
    by_cat = {}
    for c in sorted({r["category"] for r in rows}):
        sub = [r for r in rows if r["category"] == c]
        by_cat[c] = {"part_iou": round(float(np.mean([r["part_iou"] for r in sub])), 3),
                     "raw_success": round(float(np.mean([r["raw_success"] for r in sub])), 3)}
    return {"mean_part_iou": mean("part_iou"), "grounding_failures": sum(not r["grounding_ok"] for r in rows),
            "raw_success": mean("raw_success"), "top1_qgeo_success": mean("top1_qgeo_success"),
            "g_star_held": mean("g_star_held"), "g_star_held_on_part_strict": mean("g_star_on_part"),
            "by_category": by_cat, "n": len(rows)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--per-category", type=int, default=2, help="validation instances per category")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    names = validation_objects(args.per_category)
    models = ModelRegistry()
    rows: dict[str, list[dict]] = {p: [] for p in PROTOCOLS}
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ovgrasp-observations-") as store:
        for i, name in enumerate(names):
            for protocol, settings in PROTOCOLS.items():
                rows[protocol].append(measure(name, settings, models, store))
            line = "  ".join(f"{p} IoU {rows[p][-1]['part_iou']:.2f} raw {rows[p][-1]['raw_success']:.2f}"
                             for p in PROTOCOLS)
            print(f"[{i + 1}/{len(names)}] {name}: {line}", flush=True)
    results = {"protocols": {p: summary(r) | {"settings": PROTOCOLS[p]} for p, r in rows.items()},
               "objects": names, "rows": rows,
               "grounding": {"val_mean_part_iou": {"tinted": summary(rows["oracle"])["mean_part_iou"],
                                                   "untinted": summary(rows["colours"])["mean_part_iou"],
                                                   "untinted_noisy": summary(rows["sensor"])["mean_part_iou"]}},
               "generation": {"val_top1": {p: summary(r)["top1_qgeo_success"] for p, r in rows.items()},
                              "val_raw": {p: summary(r)["raw_success"] for p, r in rows.items()}},
               "trial_protocol_version": TRIAL_PROTOCOL,
               "minutes": round((time.perf_counter() - started) / 60, 1),
               "command": command_line(), "machine": machine_info()}
    merge_json(RESULTS / "observations.json", results)      # the segmentation benchmark owns its own key
    write_text(RESULTS / "observations.md", markdown(results))
    print(markdown(results))


def markdown(r: dict) -> str:
    pol = r["protocols"]
    pct = lambda v: f"{100 * v:.1f} %"  # noqa: E731
    lines = ["# Observations: oracle vs label-free vs sensor (validation instances)", "",
             f"`{r['command']}`, {r['machine']['date']}; {len(r['objects'])} validation objects "
             f"(020-039), the same seeds under each protocol, shipped weights (trained on the oracle's "
             f"clean renders), {r['minutes']} min.", "",
             "| figure | " + " | ".join(pol) + " |", "|---|" + "---|" * len(pol)]
    for key, label, fmt in (("mean_part_iou", "grounding: mean part IoU", lambda v: f"{v:.3f}"),
                            ("grounding_failures", "grounding failures", str),
                            ("raw_success", "generation: raw samples held", pct),
                            ("top1_qgeo_success", "generation: top-1 by Q_geo held", pct),
                            ("g_star_held", "g* held (GSR)", pct),
                            ("g_star_held_on_part_strict", "g* held with both fingers on the part", pct)):
        lines.append(f"| {label} | " + " | ".join(fmt(p[key]) for p in pol.values()) + " |")
    lines += ["", "Per category, part IoU (oracle / colours / sensor):", ""]
    for c in pol["oracle"]["by_category"]:
        lines.append(f"- {c}: " + " / ".join(f"{p['by_category'][c]['part_iou']:.2f}" for p in pol.values()))
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
