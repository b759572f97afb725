"""Quality and speed of the shipped generator and Q_geo on held-out instances (issue 3, item 7).

    .venv/bin/python benchmarks/bench_generation.py [--objects 50] [--candidates 100] [--temperature 0.5]
                                                    [--steps-grid 5,10,25,50] [--temperature-grid 1,0.7,0.5,0.3]
                                                    [--grid-objects N] [--no-grid]

For each held-out (test split) instance of data/grasps: one rendered partial view (the same
cached views the training reader uses, view 0), K grasps sampled from it (DDPM, T = 25,
temperature 0.5: the pipeline's defaults, collision filter on and aware of the table, as the
pipeline's is for objects on our table), every candidate judged in MuJoCo on the table (a hand
below the table top is a start collision), Q_geo scores for all of them.

    raw_success         share of all K samples that hold (the paper's raw generator)
    top1_qgeo_success   share of objects whose best kept candidate by Q_geo holds
    top10_qgeo_success  share of the top-10 kept candidates by Q_geo that hold
    coverage            share of the instance's verified positive grasps that have a sample
                        within 2 cm (TCP) and 15 deg (rotation; the two-finger hand is
                        symmetric under a half turn about its approach axis), a mode-collapse check
    part_share          per category and part: the share of held grasps with a finger on the
                        part, in the verified data and among the held samples, and held samples
                        on it per 100: the per-part mode-collapse check global coverage hides
    by_steps            the raw success and sampling time for T in the grid, both samplers
    by_temperature      raw success and coverage of DDPM, T = 25, for each temperature in its grid
    generate_ms_k100_t25  K = 100, T = 25 on one cloud, encoder included, median of 7 after a warm-up

Writes benchmarks/results/generation.json and generation.md.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import math
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, command_line, machine_info  # noqa: E402

from ovgrasp_studio import gripper  # noqa: E402
from ovgrasp_studio.atomic import write_json, write_text  # noqa: E402
from ovgrasp_studio.datagen.dataset import read_instance, read_manifest  # noqa: E402
from ovgrasp_studio.datagen.views import ViewCache, view_seed  # noqa: E402
from ovgrasp_studio.generation.checkpoint import load_generator, load_qgeo  # noqa: E402
from ovgrasp_studio.generation.qgeo import score_grasps  # noqa: E402
from ovgrasp_studio.generation.sampling import sample_grasps  # noqa: E402
from ovgrasp_studio.generation.schedulers import DEFAULT_TEMPERATURE  # noqa: E402
from ovgrasp_studio.objects.library import load_object  # noqa: E402
from ovgrasp_studio.simulation.table import TABLE_TOP_Z, run_trials_on_table  # noqa: E402

PAPER_MS = 678          # Sec. IV-G: diffusion sampling on an RTX 3090
HALF_TURN = np.diag([-1.0, -1.0, 1.0])   # about the approach (z) axis: the same two-finger grasp


def coverage(samples: np.ndarray, truth: np.ndarray, max_m: float = 0.02, max_deg: float = 15.0) -> float:
    """Share of ``truth`` (M, 4, 4) grasps with a sample (K, 4, 4) within max_m (TCP) and max_deg."""
    if not len(truth):
        return float("nan")
    tcp_s, tcp_t = gripper.tcp_positions(samples), gripper.tcp_positions(truth)
    near = np.linalg.norm(tcp_t[:, None] - tcp_s[None], axis=-1) <= max_m          # (M, K)
    cos_max = math.cos(math.radians(max_deg))
    covered = np.zeros(len(truth), bool)
    for flip in (np.eye(3), HALF_TURN):
        rel = np.einsum("mji,kjl->mkil", truth[:, :3, :3], samples[:, :3, :3] @ flip)   # R_t^T R_s
        cos = (np.trace(rel, axis1=-2, axis2=-1) - 1) / 2
        covered |= (near & (cos >= cos_max)).any(axis=1)
    return float(covered.mean())


def held_out(data_dir: str, limit: int) -> list[str]:
    names = [e["name"] for e in read_manifest(data_dir)["instances"] if e["split"] == "test"]
    by_cat: dict[str, list[str]] = {}
    for n in names:
        by_cat.setdefault(n.split("/")[0], []).append(n)
    ordered = [n for group in zip(*by_cat.values()) for n in group]     # round-robin over categories
    ordered += [n for n in names if n not in ordered]
    return ordered[:limit]


def successes(outcomes) -> np.ndarray:
    return np.array([o.success for o in outcomes], bool)


def reasons(outcomes) -> dict[str, int]:
    return dict(Counter(o.reason for o in outcomes))


def finger_part_names(part_names, ids) -> list[str | None]:
    """The dataset's (left, right) part indices (-1 = none) as names, like TrialOutcome.finger_parts."""
    return [part_names[i] if i >= 0 else None for i in ids]


def part_counts(part_names, finger_parts_of) -> dict[str, int]:
    """How many of the given grasps have a finger on each part (a grasp on two parts counts for both)."""
    counts = dict.fromkeys(part_names, 0)
    for parts in finger_parts_of:
        for name in {p for p in parts if p is not None}:
            counts[name] += 1
    return counts


def part_share_rows(per_object: list[dict]) -> dict:
    """{category: {part: {data, samples, held_per_100}}}, pooled over the category's objects."""
    out: dict[str, dict] = {}
    for row in per_object:
        cat = out.setdefault(row["object"].split("/")[0], {"data_held": 0, "samples_held": 0, "samples": 0, "parts": {}})
        cat["data_held"] += row["parts"]["data_held"]
        cat["samples_held"] += row["parts"]["samples_held"]
        cat["samples"] += row["parts"]["samples"]
        for part, (in_data, in_samples) in row["parts"]["by_part"].items():
            acc = cat["parts"].setdefault(part, [0, 0])
            acc[0] += in_data
            acc[1] += in_samples
    return {c: {part: {"data": a / max(v["data_held"], 1), "samples": b / max(v["samples_held"], 1),
                       "held_per_100": 100 * b / max(v["samples"], 1)} for part, (a, b) in v["parts"].items()}
            for c, v in sorted(out.items())}


def timing(model, cloud, k: int, steps: int, sampler: str, repeats: int = 7) -> float:
    kwargs = dict(num_candidates=k, num_steps=steps, sampler=sampler, collision_filter=True, table_z=TABLE_TOP_Z)
    sample_grasps(model, cloud, **kwargs)
    times = []
    for r in range(repeats):
        t = time.perf_counter()
        sample_grasps(model, cloud, seed=r, **kwargs)
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3


def model_info(path, kind: str) -> dict:
    from ovgrasp_studio.generation.checkpoint import default_checkpoint, read_checkpoint_info

    info = read_checkpoint_info(path or default_checkpoint(kind), kind)
    return {"path": str(path or default_checkpoint(kind)), "sha256": info.weights_sha256,
            "training_steps": (info.training or {}).get("steps")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default="data/grasps")
    ap.add_argument("--objects", type=int, default=50, help="held-out instances (round-robin over categories)")
    ap.add_argument("--candidates", type=int, default=100)
    ap.add_argument("--temperature", type=float, default=DEFAULT_TEMPERATURE, help="DDPM noise scale")
    ap.add_argument("--steps-grid", default="5,10,25,50")
    ap.add_argument("--temperature-grid", default="1,0.7,0.5,0.3", help="DDPM temperatures on the grid objects")
    ap.add_argument("--no-grid", action="store_true", help="skip the T x sampler grid")
    ap.add_argument("--grid-objects", type=int, help="run the grid on the first N objects only (default all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--generator", help="weights (default the shipped ones)")
    ap.add_argument("--qgeo", help="weights (default the shipped ones)")
    ap.add_argument("--out", default=str(RESULTS / "generation"), help="results path without suffix")
    args = ap.parse_args()

    model, qgeo = load_generator(args.generator), load_qgeo(args.qgeo)
    cache = ViewCache()
    names = held_out(args.data, args.objects)
    grid = [] if args.no_grid else [(s, int(t)) for s in ("ddpm", "ddim") for t in args.steps_grid.split(",")]
    temps = [] if args.no_grid else [float(t) for t in args.temperature_grid.split(",")]
    per_object, grid_success, grid_ms = [], {g: [] for g in grid}, {g: [] for g in grid}
    temp_success, temp_coverage = {t: [] for t in temps}, {t: [] for t in temps}
    for name in tqdm(names, desc="held-out objects", unit="object"):
        inst = read_instance(args.data, "test", name)
        view = cache.view(inst, view_seed(name, 0, args.seed))
        obj = load_object(name)
        result = sample_grasps(model, view.cloud, num_candidates=args.candidates, seed=args.seed, collision_filter=True,
                               table_z=TABLE_TOP_Z, temperature=args.temperature)
        trials = run_trials_on_table(obj, result.poses, object_pose=view.object_pose, seed=args.seed, progress=False)
        ok = successes(trials)
        q = score_grasps(qgeo, view.cloud, result.poses, seed=args.seed)
        kept = np.flatnonzero(result.kept)
        order = kept[np.argsort(-q[kept], kind="stable")] if len(kept) else np.argsort(-q, kind="stable")
        truth = view.grasps[view.labels == 1]
        held_data = inst.finger_parts[inst.label == 1]
        data_parts = part_counts(obj.part_names, (finger_part_names(obj.part_names, f) for f in held_data))
        sample_parts = part_counts(obj.part_names, (t.finger_parts for t, good in zip(trials, ok) if good))
        parts = {"data_held": int(len(held_data)), "samples_held": int(ok.sum()), "samples": int(len(ok)),
                 "by_part": {p: (data_parts[p], sample_parts[p]) for p in obj.part_names}}
        per_object.append({"parts": parts, "object": name, "raw_success": float(ok.mean()), "kept": int(len(kept)),
                           "kept_success": float(ok[kept].mean()) if len(kept) else None, "reasons": reasons(trials),
                           "top1_success": bool(ok[order[0]]), "top10_success": float(ok[order[:10]].mean()),
                           "coverage": coverage(result.poses.astype(np.float64), truth.astype(np.float64)),
                           "verified_positives": int(len(truth)), "q_geo_mean": float(q.mean()),
                           "q_geo_on_held": float(q[ok].mean()) if ok.any() else None,
                           "q_geo_on_failed": float(q[~ok].mean()) if (~ok).any() else None})
        on_grid = args.grid_objects is None or len(per_object) <= args.grid_objects
        for sampler, steps in grid if on_grid else []:
            t = time.perf_counter()
            res = sample_grasps(model, view.cloud, num_candidates=args.candidates, num_steps=steps, sampler=sampler,
                                seed=args.seed, collision_filter=True, table_z=TABLE_TOP_Z, temperature=args.temperature)
            grid_ms[(sampler, steps)].append((time.perf_counter() - t) * 1e3)
            grid_success[(sampler, steps)].append(successes(run_trials_on_table(
                obj, res.poses, object_pose=view.object_pose, seed=args.seed, progress=False)).mean())
        for temp in temps if on_grid else []:
            res = sample_grasps(model, view.cloud, num_candidates=args.candidates, seed=args.seed, temperature=temp)
            temp_success[temp].append(successes(run_trials_on_table(
                obj, res.poses, object_pose=view.object_pose, seed=args.seed, progress=False)).mean())
            temp_coverage[temp].append(coverage(res.poses.astype(np.float64), truth.astype(np.float64)))

    from ovgrasp_studio.training import qgeo_accuracy

    accuracy = qgeo_accuracy(qgeo, args.data, seed=args.seed)
    first = cache.view(read_instance(args.data, "test", names[0]), view_seed(names[0], 0, args.seed)).cloud
    gen_ms = timing(model, first, 100, 25, "ddpm")
    by_cat: dict[str, list[dict]] = {}
    for row in per_object:
        by_cat.setdefault(row["object"].split("/")[0], []).append(row)
    mean = lambda rows, key: float(np.nanmean([r[key] for r in rows]))  # noqa: E731
    results = {
        "objects": len(per_object), "candidates": args.candidates, "sampler": "ddpm", "steps": 25,
        "temperature": args.temperature,
        "raw_success": mean(per_object, "raw_success"),
        "top1_qgeo_success": mean(per_object, "top1_success"),
        "top10_qgeo_success": mean(per_object, "top10_success"),
        "kept_success": mean([r for r in per_object if r["kept_success"] is not None], "kept_success"),
        "kept_fraction": float(np.mean([r["kept"] for r in per_object])) / args.candidates,
        "raw_reasons": {k: sum(r["reasons"].get(k, 0) for r in per_object)
                        for k in sorted({k for r in per_object for k in r["reasons"]})},
        "coverage": mean(per_object, "coverage"),
        "qgeo_accuracy": accuracy["accuracy"], "qgeo_held_out": accuracy,
        "generate_ms_k100_t25": round(gen_ms, 1), "paper_generate_ms_rtx3090": PAPER_MS,
        "by_steps_objects": len(grid_success[grid[0]]) if grid else 0,
        "by_steps": [{"sampler": s, "steps": t, "success": float(np.mean(grid_success[(s, t)])),
                      "ms": round(float(np.median(grid_ms[(s, t)])), 1)} for s, t in grid],
        "by_temperature": [{"temperature": t, "success": float(np.mean(temp_success[t])),
                            "coverage": float(np.mean(temp_coverage[t]))} for t in temps],
        "part_share": part_share_rows(per_object),
        "by_category": {c: {"raw_success": mean(rows, "raw_success"), "top1_qgeo_success": mean(rows, "top1_success"),
                            "coverage": mean(rows, "coverage"), "objects": len(rows)} for c, rows in sorted(by_cat.items())},
        "per_object": per_object,
        "targets": {"top1_qgeo_success": 0.85, "raw_success": 0.60, "generate_ms_k100_t25": 300,
                    "t5_within_points_of_t25": 5},
        "weights": {"generator": model_info(args.generator, "generator"), "qgeo": model_info(args.qgeo, "qgeo")},
        "command": command_line(), "machine": machine_info(),
    }
    write_json(f"{args.out}.json", results)
    write_text(f"{args.out}.md", markdown(results))
    print(markdown(results))


def markdown(r: dict) -> str:
    pct = lambda v: "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f} %"  # noqa: E731
    lines = [
        "# Generator and Q_geo on held-out instances",
        "",
        f"`{r['command']}` on {r['machine']['cpu']} ({r['machine']['cpu_count']} cores, load "
        f"{r['machine']['load_average_1m']}), {r['machine']['date']}.",
        f"{r['objects']} held-out objects, one partial view each, K = {r['candidates']}, DDPM, T = 25, "
        f"temperature {r.get('temperature', 1.0):g}, collision filter on.",
        "",
        "| metric | ours | target |",
        "|---|---|---|",
        f"| raw sample success (MuJoCo) | {pct(r['raw_success'])} | ≥ 60 % |",
        f"| top-1 by Q_geo success | {pct(r['top1_qgeo_success'])} | ≥ 85 % |",
        f"| top-10 by Q_geo success | {pct(r['top10_qgeo_success'])} | |",
        f"| success of the samples the collision filter keeps ({pct(r['kept_fraction'])} of them) | "
        f"{pct(r['kept_success'])} | |",
        f"| coverage of verified grasps (2 cm, 15°) | {pct(r['coverage'])} | |",
        f"| Q_geo accuracy, held-out grasps | {pct(r['qgeo_accuracy'])} | paper 83.56 % |",
        f"| K = 100, T = 25 generation | {r['generate_ms_k100_t25']:.0f} ms (2-core CPU) | ≤ 300 ms; paper {PAPER_MS} ms (RTX 3090) |",
        "",
    ]
    lines += ["MuJoCo outcomes of all raw samples: " + ", ".join(f"{k} {v}" for k, v in r["raw_reasons"].items()) + ".", ""]
    if r["by_steps"]:
        lines += [f"Sampling steps on the first {r['by_steps_objects']} objects (raw samples, K = {r['candidates']}):", "",
                  "| sampler | T | raw success | ms (K = 100, incl. encoder and filter) |", "|---|---|---|---|"]
        lines += [f"| {b['sampler']} | {b['steps']} | {pct(b['success'])} | {b['ms']:.0f} |" for b in r["by_steps"]]
        lines.append("")
    if r.get("by_temperature"):
        lines += [f"DDPM temperature on the first {r['by_steps_objects']} objects (raw samples, T = 25, no filter; "
                  "1 is the exact reverse process):", "", "| temperature | raw success | coverage |", "|---|---|---|"]
        lines += [f"| {b['temperature']:g} | {pct(b['success'])} | {pct(b['coverage'])} |" for b in r["by_temperature"]]
        lines.append("")
    if r.get("part_share"):
        lines += ["Parts under the fingers of held grasps, per category: share in the verified data (held-out "
                  "instances) vs among the held samples, and held samples on the part per 100 "
                  "(a grasp on two parts counts for both):", "",
                  "| category | part | data | samples | held on it / 100 samples |", "|---|---|---|---|---|"]
        lines += [f"| {c} | {p} | {pct(v['data'])} | {pct(v['samples'])} | {v['held_per_100']:.1f} |"
                  for c, parts in r["part_share"].items() for p, v in parts.items()]
        lines.append("")
    lines += ["| category | objects | raw success | top-1 by Q_geo | coverage |", "|---|---|---|---|---|"]
    lines += [f"| {c} | {v['objects']} | {pct(v['raw_success'])} | {pct(v['top1_qgeo_success'])} | {pct(v['coverage'])} |"
              for c, v in r["by_category"].items()]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    torch.set_num_threads(2)
    main()
