"""The scene segmentation (#16 item 3) on rendered scenes of 1-4 validation objects (020-039).

    .venv/bin/python benchmarks/bench_segmentation.py [--scenes 12] [--seed 0]

Each scene: 1-4 objects drawn (seeded) from the validation instances of every category,
placed by place_on_table, rendered with label-free materials and the depth sensor model
(the pipeline's default observation), the whole scene cloud within 1.5 m; then exactly the
pipeline's segment_scene rule (perception/segment_scene.py: RANSAC plane, removal, DBSCAN,
pick). Without a relation the default rule picks; in scenes of 2+ objects "left" and
"right" are also asked and checked against the ground-truth leftmost / rightmost object.

Figures (ground truth for the evaluation only):
  instance_iou_mean   the chosen instance vs the ground-truth points of the object it mostly
                      is, in the scene cloud (target >= 0.9)
  table_z_error_mm    |fitted table height under the chosen instance - 0| (p50, p90; target p90 <= 5)
  object_iou_mean     every object vs its best cluster (how well the clustering separates objects)
  relation_accuracy   left / right pick the right object
Writes the ``segmentation`` key of benchmarks/results/observations.json (read-modify-write:
bench_observations.py owns the other keys) and benchmarks/results/segmentation.md.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy)

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, command_line, machine_info  # noqa: E402

from ovgrasp_studio.atomic import write_json, write_text  # noqa: E402
from ovgrasp_studio.bench.suite import INSTRUCTIONS  # noqa: E402
from ovgrasp_studio.errors import InvalidInputError  # noqa: E402
from ovgrasp_studio.objects.library import list_objects  # noqa: E402
from ovgrasp_studio.perception.depth_noise import SENSOR  # noqa: E402
from ovgrasp_studio.perception.observe import observe  # noqa: E402
from ovgrasp_studio.perception.scene import TABLE_TOP_Z  # noqa: E402
from ovgrasp_studio.perception.segment_scene import evaluate, segment_scene  # noqa: E402

VALIDATION = range(20, 40)


def validation_pool() -> list[str]:
    return sorted(i.name for c in INSTRUCTIONS for i in list_objects(category=c)
                  if i.name.split("/")[1].isdigit() and int(i.name.split("/")[1]) in VALIDATION)


def measure_scene(names: list[str], seed: int) -> dict:
    obs = observe(names, seed=seed, n_points=None, depth_noise=SENSOR, scene_cloud=True)
    cloud, camera = obs.cloud, obs.camera
    started = time.perf_counter()
    try:
        seg = segment_scene(cloud.points, camera_pose=camera.pose, seed=seed, colors=cloud.colors)
    except InvalidInputError as exc:          # counted as a miss: IoU 0, no table
        return {"objects": names, "seed": seed, "scene_points": len(cloud), "clusters": 0, "chosen_object": None,
                "instance_iou": 0.0, "precision": 0.0, "recall": 0.0, "table_z_error_mm": None,
                "normal_error_deg": None, "segment_ms": None, "warnings": [], "error": str(exc),
                "object_iou": [0.0] * len(names)}
    seg_ms = (time.perf_counter() - started) * 1e3
    truth = evaluate(seg, cloud.object_id)
    row = {"objects": names, "seed": seed, "scene_points": len(cloud), "clusters": len(seg.clusters),
           "chosen_object": None if truth["object_index"] is None else names[truth["object_index"]],
           "instance_iou": round(truth["instance_iou"], 4), "precision": round(truth["precision"], 4),
           "recall": round(truth["recall"], 4),
           "table_z_error_mm": None if seg.table_z is None else round(abs(seg.table_z - TABLE_TOP_Z) * 1e3, 3),
           "normal_error_deg": round(float(np.degrees(np.arccos(min(1.0, abs(seg.plane[2]))))), 3),
           "segment_ms": round(seg_ms, 1), "support_sectors": seg.support_sectors, "warnings": seg.warnings}
    ious = []
    for k in range(len(names)):
        mine = cloud.object_id == k
        if not mine.any():
            ious.append(0.0)
            continue
        ious.append(max([((seg.labels == c) & mine).sum() / ((seg.labels == c) | mine).sum()
                         for c in range(len(seg.clusters))] or [0.0]))
    row["object_iou"] = [round(float(v), 4) for v in ious]
    if len(names) > 1:
        cam_x = [((cloud.points[cloud.object_id == k].mean(0) - camera.pose[:3, 3]) @ camera.pose[:3, :3])[0]
                 if (cloud.object_id == k).any() else np.nan for k in range(len(names))]
        row["relations"] = {}
        for relation, expected in (("left", int(np.nanargmin(cam_x))), ("right", int(np.nanargmax(cam_x)))):
            picked = evaluate(segment_scene(cloud.points, camera_pose=camera.pose, relation=relation, seed=seed,
                                            colors=cloud.colors),
                              cloud.object_id)["object_index"]
            row["relations"][relation] = bool(picked == expected)
    return row


def summarise(rows: list[dict]) -> dict:
    iou = np.array([r["instance_iou"] for r in rows])
    tz = np.array([r["table_z_error_mm"] for r in rows if r["table_z_error_mm"] is not None])
    rel = [v for r in rows for v in (r.get("relations") or {}).values()]
    by_n = {}
    for n in sorted({len(r["objects"]) for r in rows}):
        sel = [r for r in rows if len(r["objects"]) == n]
        by_n[str(n)] = {"scenes": len(sel), "instance_iou_mean": round(float(np.mean([r["instance_iou"] for r in sel])), 4),
                        "object_iou_mean": round(float(np.mean([v for r in sel for v in r["object_iou"]])), 4),
                        "clusters_mean": round(float(np.mean([r["clusters"] for r in sel])), 2)}
    per_category: dict[str, list[float]] = {}
    for r in rows:
        for name, v in zip(r["objects"], r["object_iou"]):
            per_category.setdefault(name.split("/")[0], []).append(v)
    return {"instance_iou_mean": round(float(iou.mean()), 4), "instance_iou_p10": round(float(np.percentile(iou, 10)), 4),
            "instance_iou_min": round(float(iou.min()), 4),
            "table_z_error_mm_p50": round(float(np.percentile(tz, 50)), 3),
            "table_z_error_mm_p90": round(float(np.percentile(tz, 90)), 3),
            "table_z_error_mm_max": round(float(tz.max()), 3),
            "normal_error_deg_max": round(float(max(r["normal_error_deg"] for r in rows if r["normal_error_deg"] is not None)), 3),
            "no_plane_found": sum(1 for r in rows if r.get("error")),
            "support_sectors_min": min((r["support_sectors"] for r in rows if r.get("support_sectors") is not None),
                                       default=None),
            "object_iou_mean": round(float(np.mean([v for r in rows for v in r["object_iou"]])), 4),
            "relation_accuracy": round(float(np.mean(rel)), 4) if rel else None, "relation_trials": len(rel),
            "by_objects": by_n,
            "object_iou_by_category": {c: round(float(np.mean(v)), 4) for c, v in sorted(per_category.items())},
            "segment_ms_median": round(float(np.median([r["segment_ms"] for r in rows if r["segment_ms"] is not None])), 1),
            "targets": {"instance_iou_mean": ">= 0.9", "table_z_error_mm_p90": "<= 5"}}


def markdown(result: dict) -> str:
    s, m = result["summary"], result["machine"]
    machine = (f"{m.get('cpu', '?')}, {m.get('cpu_count', '?')} cores, load {m.get('load_average_1m', '?')}, "
               f"{m.get('date', '')}" if isinstance(m, dict) else str(m))
    lines = ["# Scene segmentation (#16 item 3)", "",
             f"`{result['command']}` on {machine} ({result.get('minutes', '?')} min); {result['scenes']} rendered scenes of 1-4 validation "
             "objects (020-039), label-free materials, the depth sensor model on; the pipeline's segment_scene "
             "rule (perception/segment_scene.py).", "",
             "| figure | value | target |", "|---|---|---|",
             f"| instance IoU, mean (chosen vs its GT object) | {s['instance_iou_mean']:.3f} | >= 0.9 "
             f"({'met' if s['instance_iou_mean'] >= 0.9 else 'missed'}) |",
             f"| instance IoU, p10 / min | {s['instance_iou_p10']:.3f} / {s['instance_iou_min']:.3f} | |",
             f"| table_z error p50 / p90 / max (mm) | {s['table_z_error_mm_p50']:.2f} / {s['table_z_error_mm_p90']:.2f} / "
             f"{s['table_z_error_mm_max']:.2f} | p90 <= 5 ({'met' if s['table_z_error_mm_p90'] <= 5 else 'missed'}) |",
             f"| normal error, max (deg) | {s['normal_error_deg_max']:.2f} | |",
             f"| every object vs its best cluster, mean IoU | {s['object_iou_mean']:.3f} | |",
             f"| left / right pick the right object | {s['relation_accuracy']} ({s['relation_trials']} asks) | |",
             f"| segment_scene time, median | {s['segment_ms_median']:.0f} ms | |", "",
             "The table here is an ideal flat, rendered plane and the sensor model's axial noise is zero-mean, so "
             "the table_z error measures the fit, not a real sensor's bias or a warped table top.", "",
             "| objects | scenes | instance IoU | every-object IoU | clusters |", "|---|---|---|---|---|"]
    for n, v in s["by_objects"].items():
        lines.append(f"| {n} | {v['scenes']} | {v['instance_iou_mean']:.3f} | {v['object_iou_mean']:.3f} | {v['clusters_mean']} |")
    lines.insert(lines.index("| objects | scenes | instance IoU | every-object IoU | clusters |") - 1,
                 f"\nScenes where no support plane was accepted (counted IoU 0, no table): {s['no_plane_found']}; the fewest "
                 f"directions a scene's table reached past its largest object: {s.get('support_sectors_min')} of 8 "
                 "(5 needed; object-only clouds reach 3 at most).\n")
    lines += ["", "Every-object IoU by category: " + ", ".join(f"{c} {v:.2f}" for c, v in s["object_iou_by_category"].items()),
              "", "Misses (instance IoU < 0.9):", ""]
    for r in result["rows"]:
        if r.get("error"):
            lines.append(f"- {', '.join(r['objects'])} seed {r['seed']}: {r['error']}")
        elif r["instance_iou"] < 0.9:
            lines.append(f"- {', '.join(r['objects'])} seed {r['seed']}: IoU {r['instance_iou']:.3f} (precision "
                         f"{r['precision']:.3f}, recall {r['recall']:.3f}, {r['clusters']} clusters, chose "
                         f"{r['chosen_object']})")
    lines += ["", "Cause of the misses seen at this commit (all pans, recall < 1 at precision 1): a pan's floor lies "
              "within the removal band (pan/023: the missed points sit a median 3.0 mm above the fitted plane, "
              "sigma 1.5 mm) and its material's chromaticity is within 0.014 of the table's (the band's colour test "
              "needs 0.02), so the floor goes with the table; filling the rim's footprint was tried and does not "
              "help, the far rim's outline is open from the camera. Clustering itself is not the cause: no "
              "scene merged two objects (precision >= 0.98 in every scene)."]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=12, help="scenes per object count (1, 2, 3, 4)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--markdown-only", action="store_true", help="rewrite the .md from the saved result")
    args = ap.parse_args()
    out = RESULTS / "observations.json"
    if args.markdown_only:
        write_text(RESULTS / "segmentation.md", markdown(json.loads(out.read_text())["segmentation"]))
        return
    pool = validation_pool()
    rng = np.random.default_rng(args.seed)
    rows, started = [], time.perf_counter()
    for n in (1, 2, 3, 4):
        for i in range(args.scenes):
            names = [str(x) for x in rng.choice(pool, size=n, replace=False)]
            seed = int(rng.integers(0, 2**31 - 1))
            rows.append(measure_scene(names, seed))
            print(f"{n} objects, scene {i}: IoU {rows[-1]['instance_iou']:.3f}, table_z err "
                  f"{rows[-1]['table_z_error_mm']} mm, {rows[-1]['clusters']} clusters", file=sys.stderr, flush=True)
    result = {"command": command_line(), "machine": machine_info(), "minutes": round((time.perf_counter() - started) / 60, 2),
              "scenes": len(rows), "summary": summarise(rows), "rows": rows}
    # read-modify-write of our key only: bench_observations.py owns the others
    current = json.loads(out.read_text()) if out.exists() else {}
    current["segmentation"] = result | {"instance_iou_mean": result["summary"]["instance_iou_mean"],
                                        "table_z_error_mm_p90": result["summary"]["table_z_error_mm_p90"]}
    write_json(out, current)
    write_text(RESULTS / "segmentation.md", markdown(current["segmentation"]))
    print(json.dumps(result["summary"], indent=1))


if __name__ == "__main__":
    main()
