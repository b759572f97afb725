"""SAM's fast-mode speed-ups at equal grounding quality (#14 item 3), side by side in one run.

    .venv/bin/python benchmarks/bench_sam_quality.py [--per-category 1] [--threads 1]

On the validation objects (instances 024-039, as bench_open_vocab_grounding: the method's own
observation and segmentation, 6 views at 256 px, the geometric proposals, the offline scorer at
its tau_s, "grasp the {object} by its {part}" for every labelled part), each object's views are
segmented twice, alternating which goes first:

    now     each view decoded on its tile's tokens and 6 tokens of context (--margin), the views'
            prompts decoded in parallel (1 thread each): the pipeline's default
    before  each view decoded on the whole 1024² canvas, one prompt at a time: what the tile
            windows and the parallel decodes replaced

Both segment the same cloud and views (each runs the stage whole: the one encoder pass of the
tiled canvas, then its decodes), so the difference in part IoU is the speed-ups' and nothing
else's. The target: mean part IoU on the seen categories within 0.01 of "before" (the held-out
categories are reported, never a criterion: they choose nothing). Writes the ``equal_quality``
key of benchmarks/results/latency.json and sam_quality.md (``--margin M``: ``equal_quality_margin_M``
and sam_quality_margin_M.md).
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_open_vocab_grounding import ground, method_cloud, pick_instances  # noqa: E402
from common import RESULTS, command_line, machine_info, merge_json  # noqa: E402

from ovgrasp_studio.atomic import write_text  # noqa: E402
from ovgrasp_studio.grounding.sam.fast import WINDOW_MARGIN  # noqa: E402

def modes(margin: int) -> dict:
    """The two decodings compared; ``margin``: the tile windows' context in "now"."""
    return {"now": {"tile_windows": True, "parallel_decodes": True, "window_margin": margin},
            "before": {"tile_windows": False, "parallel_decodes": False}}
TARGET_IOU_DELTA = 0.01


def segment(sam, views, points, mode: dict, top_band: float, waist: bool) -> tuple[list, float]:
    """(masks per view, seconds of the SAM stage: encoder pass and decodes) under ``mode``; ``sam``
    is the mode's own backend, so neither finds the other's embedding in its cache."""
    from ovgrasp_studio.grounding.proposals import with_geometry_proposals
    from ovgrasp_studio.grounding.sam import segment_views_fast

    started = time.perf_counter()
    found = segment_views_fast(sam, views, points, tile_windows=mode["tile_windows"],
                               **({"window_margin": mode["window_margin"]} if "window_margin" in mode else {}))
    seconds = time.perf_counter() - started
    return [f.masks for f in with_geometry_proposals(found, views, points, top_band, waist)], seconds


def summary(rows: list[dict], mode: str) -> dict:
    by: dict = {}
    for r in rows:
        by.setdefault((r["category"], r["part"]), []).append(r[mode])
    return {"mean_part_iou": round(float(np.mean([np.mean(v) for v in by.values()])), 4), "n": len(rows)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--per-category", type=int, default=1)
    ap.add_argument("--categories", default=None, help="comma-separated (default: every library category)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2, help="SAM's threads (the pipeline's default: 2)")
    ap.add_argument("--margin", type=int, default=WINDOW_MARGIN,
                    help="tokens of context around each tile window in the 'now' mode (the default: the pipeline's)")
    ap.add_argument("--out", default=str(RESULTS / "latency.json"))
    args = ap.parse_args()

    from ovgrasp_studio.grounding.instruction import make_parser
    from ovgrasp_studio.grounding.sam.onnx_backend import OnnxSamBackend
    from ovgrasp_studio.grounding.scorer import make_scorer
    from ovgrasp_studio.grounding.views import render_views
    from ovgrasp_studio.grounding.vocabulary import VOCABULARY
    from ovgrasp_studio.objects.library import categories, load_object
    from ovgrasp_studio.objects.splits import is_heldout
    from ovgrasp_studio.pipeline.params import PipelineParams

    scorer, parser = make_scorer("offline"), make_parser("rules")
    compared = modes(args.margin)
    sams = {m: OnnxSamBackend(None, threads=args.threads, parallel_decodes=c["parallel_decodes"]) for m, c in compared.items()}
    defaults = PipelineParams()
    cats = args.categories.split(",") if args.categories else list(categories())
    names = [n for c in cats for n in pick_instances(c, "val", args.per_category)]
    rows: list[dict] = []
    seconds = {m: [] for m in compared}
    started = time.perf_counter()
    for i, name in enumerate(names):
        obj = load_object(name)
        cloud = method_cloud(name, args.seed)
        views = render_views(cloud.points, cloud.colors, defaults.n_views, defaults.view_size)
        masks = {}
        for mode in (list(compared) if i % 2 == 0 else list(compared)[::-1]):
            masks[mode], s = segment(sams[mode], views, cloud.points, compared[mode], defaults.top_band_m, defaults.waist)
            seconds[mode].append(s)
        emb = {m: [scorer.encode_masks(v, k) if len(k) else np.zeros((0, scorer.embed_dim), np.float32)
                   for v, k in zip(views, masks[m])] for m in compared}
        entry = VOCABULARY[obj.category]
        line = []
        for pid, part in enumerate(obj.part_names):
            text = f"grasp the {entry['display']} by its {entry['parts'][part][0]}"
            truth = cloud.part_id == pid
            row = {"object": name, "category": obj.category, "part": part,
                   "suite": "unseen" if is_heldout(obj.category) else "seen"}
            for m in compared:
                row[m] = ground(scorer, parser, text, cloud, views, masks[m], emb[m], truth)["iou"]
            rows.append(row)
            line.append(f"{part} {row['now']:.2f}/{row['before']:.2f}")
        print(f"[{i + 1}/{len(names)}] {name}: " + ", ".join(line)
              + f"  ({seconds['now'][-1] * 1e3:.0f} vs {seconds['before'][-1] * 1e3:.0f} ms)", flush=True)

    suites = {}
    for suite in ("seen", "unseen", "all"):
        picked = [r for r in rows if suite in ("all", r["suite"])]
        if picked:
            now, before = summary(picked, "now"), summary(picked, "before")
            suites[suite] = {"now": now["mean_part_iou"], "before": before["mean_part_iou"],
                             "delta": round(now["mean_part_iou"] - before["mean_part_iou"], 4), "n": now["n"]}
    ms = {m: round(float(np.median(v)) * 1e3, 1) for m, v in seconds.items()}
    result = {"split": "val", "instances": "024-039", "per_category": args.per_category, "threads": args.threads,
              "modes": compared, "mean_part_iou": suites, "segment_ms_median": ms,
              "speedup": round(ms["before"] / ms["now"], 2), "target_iou_delta": TARGET_IOU_DELTA,
              "equal_quality": abs(suites["seen"]["delta"]) <= TARGET_IOU_DELTA,
              "rows": rows, "minutes": round((time.perf_counter() - started) / 60, 1),
              "command": command_line(), "machine": machine_info()}
    key = "equal_quality" if args.margin == WINDOW_MARGIN else f"equal_quality_margin_{args.margin}"
    merge_json(Path(args.out), {key: result})
    write_text(Path(args.out).with_name(f"sam_quality{key.removeprefix('equal_quality')}.md"), markdown(result))
    print(markdown(result))


def markdown(r: dict) -> str:
    m = r["machine"]
    lines = ["# SAM fast mode: today's decoding vs what it replaced, at equal grounding quality", "",
             f"`{r['command']}` on {m['cpu']} ({m['cpu_count']} cores, load {m['load_average_1m']}), {m['date']}, "
             f"{r['minutes']} min. Validation objects {r['instances']}, {r['per_category']} per category; "
             "the same cloud and views for both.", "",
             f"| | now: tile windows (margin {r['modes']['now']['window_margin']}), parallel decodes "
             "| before: whole canvas, one at a time | now − before |",
             "|---|---|---|---|"]
    for suite, s in r["mean_part_iou"].items():
        lines.append(f"| mean part IoU, {suite} ({s['n']} parts) | {s['now']:.4f} | {s['before']:.4f} | {s['delta']:+.4f} |")
    ms = r["segment_ms_median"]
    lines += [f"| SAM stage per object (encode + decode), median ms | {ms['now']:.0f} | {ms['before']:.0f} | {r['speedup']:.2f}× faster |",
              "", f"Equal quality (|Δ IoU| ≤ {r['target_iou_delta']} on the seen categories; the held-out ones "
              f"choose nothing): **{'yes' if r['equal_quality'] else 'no'}**."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
