"""The diffusion generator against the classical antipodal baseline, in the real pipeline (issue 18 item 5).

    .venv/bin/python benchmarks/bench_antipodal.py [--objects mug/020,bottle/021,...] [--threads 1]

The whole pipeline (run_pipeline: every stage, MuJoCo included, shipped weights, default
settings) on each validation object (instances 020-039, never the test split's 040-059) twice,
the same seed and observation each time: ``--generator diffusion`` (the method) and
``--generator antipodal`` (generation/antipodal_cloud.py: friction-cone pairs on the observed
cloud, nothing learned). Both are ranked by the same Q_geo and Eq. 5-9. Per object and generator:

    raw_success        share of all K candidates held in MuJoCo (the simulate stage judges every one)
    kept               candidates the collision check kept; kept_success: the share of those held
    top1_qgeo_success  whether the best kept candidate by Q_geo holds (False when none is kept)
    g_star_held        whether the run's own g* (Eq. 9) holds
    generation_ms      the sampler's time in the run: encode + generate (normals + pairs + poses +
                       check for the baseline), one thread, on a machine other work shares

A baseline run that finds no antipodal pair at all fails at generate; it is listed with its
error and counts as 0 held in the means (a generator with no candidate holds nothing).
Writes benchmarks/results/antipodal.json and antipodal.md.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_observations import judged_candidates  # noqa: E402
from common import RESULTS, command_line, machine_info  # noqa: E402

from ovgrasp_studio.atomic import write_json, write_text  # noqa: E402
from ovgrasp_studio.bench.suite import INSTRUCTIONS  # noqa: E402
from ovgrasp_studio.errors import OvgraspError  # noqa: E402
from ovgrasp_studio.pipeline.models import ModelRegistry  # noqa: E402
from ovgrasp_studio.pipeline.params import GENERATORS, PipelineParams  # noqa: E402
from ovgrasp_studio.pipeline.run import run_pipeline  # noqa: E402
from ovgrasp_studio.pipeline.source import Source  # noqa: E402
from ovgrasp_studio.session import SessionStore  # noqa: E402
from ovgrasp_studio.simulation.params import TRIAL_PROTOCOL  # noqa: E402

OBJECTS = ("mug/020", "bottle/021", "box/022", "hammer/023", "pan/024", "bowl/025", "spatula/026", "knife/027")
VALIDATION = range(20, 40)


def measure(name: str, generator: str, models: ModelRegistry, store: str) -> dict:
    category = name.split("/")[0]
    part, instruction = INSTRUCTIONS[category]
    params = PipelineParams(record_rollouts=0, generator=generator)
    row = {"object": name, "category": category, "generator": generator}
    try:
        result = run_pipeline(Source.library(name), instruction, params, store_root=store, progress=False,
                              models=models, keep_sam_embeddings=False)
    except OvgraspError as exc:
        return row | {"error": exc.message, "candidates": 0, "kept": 0, "raw_success": 0.0, "kept_success": None,
                      "top1_qgeo_success": False, "g_star_held": False, "generation_ms": None}
    _, held, kept, top1 = judged_candidates(store, result["session"])
    with SessionStore(store).open(result["session"]) as session:
        summary = session.manifest["stages"]["generate"]["summary"]
    t = result["timings_ms"]
    best = result["best"]
    return row | {"candidates": int(len(held)), "kept": int(kept.sum()), "raw_success": float(held.mean()),
                  "kept_success": float(held[kept].mean()) if kept.any() else None,
                  "top1_qgeo_success": bool(top1 is not None and held[top1]),
                  "g_star_held": bool(best is not None and best["outcome"]["success"]),
                  "generation_ms": round(t["encode"] + t["generate"], 1), "stats": summary.get("stats")}


def summary(rows: list[dict]) -> dict:
    mean = lambda key: round(float(np.mean([r[key] for r in rows])), 4)  # noqa: E731
    times = [r["generation_ms"] for r in rows if r["generation_ms"] is not None]
    return {"raw_success": mean("raw_success"), "top1_qgeo_success": mean("top1_qgeo_success"),
            "g_star_held": mean("g_star_held"), "no_candidates": sum("error" in r for r in rows),
            "no_kept_candidate": sum(r["kept"] == 0 for r in rows),
            "median_generation_ms": round(statistics.median(times), 1) if times else None, "n": len(rows)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", default=",".join(OBJECTS), help="validation instances, comma-separated")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    names = [n.strip() for n in args.objects.split(",") if n.strip()]
    bad = [n for n in names if not n.split("/")[-1].isdigit() or int(n.split("/")[-1]) not in VALIDATION]
    if bad:
        sys.exit(f"not validation instances (020-039): {', '.join(bad)}")
    models = ModelRegistry()
    rows: dict[str, list[dict]] = {g: [] for g in GENERATORS}
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ovgrasp-antipodal-") as store:
        for i, name in enumerate(names):
            for generator in GENERATORS:
                rows[generator].append(measure(name, generator, models, store))
            line = "  ".join(f"{g}: raw {rows[g][-1]['raw_success']:.2f} top-1 {rows[g][-1]['top1_qgeo_success']}"
                             for g in GENERATORS)
            print(f"[{i + 1}/{len(names)}] {name}: {line}", flush=True)
    results = {"generators": {g: summary(r) for g, r in rows.items()}, "objects": names, "rows": rows,
               "trial_protocol_version": TRIAL_PROTOCOL, "minutes": round((time.perf_counter() - started) / 60, 1),
               "command": command_line(), "machine": machine_info()}
    write_json(RESULTS / "antipodal.json", results)
    write_text(RESULTS / "antipodal.md", markdown(results))
    print(markdown(results))


def markdown(r: dict) -> str:
    pct = lambda v: "—" if v is None else f"{100 * v:.0f} %"  # noqa: E731
    gens = list(r["generators"])
    lines = ["# Diffusion vs the antipodal baseline (validation instances)", "",
             f"`{r['command']}`, {r['machine']['date']}; {len(r['objects'])} validation objects (020-039), the "
             f"pipeline at its defaults (K = 100; diffusion T = 25 DDPM), the same seed and observation for both "
             f"generators, {r['minutes']} min. Generation time: encode + generate of the run, one thread, on a "
             "shared 2-core machine (load-dependent).", "",
             "| figure | " + " | ".join(gens) + " |", "|---|" + "---|" * len(gens)]
    for key, label, fmt in (("raw_success", "raw candidates held", pct),
                            ("top1_qgeo_success", "top-1 by Q_geo held", pct),
                            ("g_star_held", "g* held (Eq. 9)", pct),
                            ("no_candidates", "objects with no candidate (no antipodal pair)", str),
                            ("no_kept_candidate", "objects with no collision-free candidate", str),
                            ("median_generation_ms", "median generation time (ms)", str)):
        lines.append(f"| {label} | " + " | ".join(fmt(r["generators"][g][key]) for g in gens) + " |")
    lines += ["", "| object | " + " | ".join(f"{g}: raw held | kept (held) | top-1 Q_geo | ms" for g in gens) + " |",
              "|---|" + "---|---|---|---|" * len(gens)]
    for i, name in enumerate(r["objects"]):
        cells = []
        for g in gens:
            row = r["rows"][g][i]
            if "error" in row:
                cells += ["no pair", "—", "—", "—"]
            else:
                cells += [pct(row["raw_success"]), f"{row['kept']} ({pct(row['kept_success'])})",
                          "held" if row["top1_qgeo_success"] else "not held", f"{row['generation_ms']:.0f}"]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
