"""Branch B as stages: parse → views → segment → score → fuse (Sec. III-B).

Files (``stages/<stage>/``):
  parse    target.json            object, part, relation, the prompt the scorer encodes
  views    view_<v>.png, views.npz (rgb, depth, index, K, world_to_camera, angles per view)
  segment  masks_<v>.npz          SAM proposals of view v (masks, predicted_iou, stability, prompts, segment)
  score    scores.parquet         one row per (view, mask): s_{v,k} of Eq. (2)
  fuse     point_scores.npy       S(p) of Eq. (4), −inf where no view's best mask covers p
           point_view.npy         the view whose s_v* gave S(p) (−1 for none)
           best_masks.json        per view: m_v*, s_v*
tau_s is applied at ranking time, so sliding it never re-runs SAM or the scorer.
"""

from __future__ import annotations

import time

import numpy as np

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.pipeline.graph import RunContext
from ovgrasp_studio.pipeline.observe import load_cloud


def cloud(ctx: RunContext):
    return ctx.remember("cloud", lambda: load_cloud(ctx.session))


def run_parse(ctx: RunContext) -> dict:
    from ovgrasp_studio.grounding.instruction import part_prompt

    target = ctx.models.parser().parse(ctx.inputs["instruction"])
    record = target.to_dict() | {"prompt": part_prompt(target)}
    obj_category = ctx.inputs.get("category")
    if obj_category and target.object != obj_category:
        record["warning"] = (f"the instruction names a {target.object}, the scene holds a {obj_category}; "
                             "grounding will look for the named part anyway")
    ctx.session.save_json("parse", "target", record)
    ctx.memo["target"] = record
    return {"object": target.object, "part": target.part, "prompt": record["prompt"]}


def load_target(ctx: RunContext) -> dict:
    return ctx.remember("target", lambda: ctx.session.load_json("parse", "target"))


def run_views(ctx: RunContext) -> dict:
    from ovgrasp_studio.grounding.views import render_views

    pc = cloud(ctx)
    views = render_views(pc.points, pc.colors, n_views=ctx.params.n_views, image_size=ctx.params.view_size)
    stacked = {key: np.stack([v.to_arrays()[key] for v in views]) for key in views[0].to_arrays()}
    ctx.session.save_npz("views", "views", **stacked)
    for i, view in enumerate(views):
        ctx.session.save_png("views", f"view_{i}", view.rgb)
    ctx.memo["views"] = views
    return {"views": len(views), "size": list(views[0].size)}


def load_views(ctx: RunContext) -> list:
    from ovgrasp_studio.grounding.views import View

    def load():
        stacked = ctx.session.load_npz("views", "views")
        return [View.from_arrays({k: v[i] for k, v in stacked.items()}) for i in range(len(stacked["index"]))]

    return ctx.remember("views", load)


def run_segment(ctx: RunContext) -> dict:
    from ovgrasp_studio.grounding.sam import segment_views_everything, segment_views_fast

    views, sam = load_views(ctx), ctx.models.sam(ctx.params)
    if ctx.params.sam_mode == "fast":
        per_view = segment_views_fast(sam, views, cloud(ctx).points)
    else:
        per_view = segment_views_everything(sam, views)
    for i, masks in enumerate(per_view):
        ctx.session.save_npz("segment", f"masks_{i}", **masks.to_arrays())
    ctx.memo["masks"] = per_view
    counts = [len(m) for m in per_view]
    if sum(counts) == 0:
        raise OvgraspError("SAM found no mask in any view", hint="check the cloud's colors and density, "
                           "or try --sam-mode everything")
    return {"masks_per_view": counts}


def load_masks(ctx: RunContext) -> list:
    from ovgrasp_studio.grounding.sam import ViewMasks

    return ctx.remember("masks", lambda: [ViewMasks.from_arrays(ctx.session.load_npz("segment", f"masks_{i}"))
                                          for i in range(ctx.params.n_views)])


def run_score(ctx: RunContext) -> dict:
    scorer = ctx.models.scorer(ctx.params)
    text = scorer.encode_text([load_target(ctx)["prompt"]])
    views, masks = load_views(ctx), load_masks(ctx)
    rows = {"view": [], "mask": [], "score": []}
    for v, (view, view_masks) in enumerate(zip(views, masks)):
        if len(view_masks) == 0:
            continue
        scores = scorer.score(text, scorer.encode_masks(view.rgb, view_masks.masks))[:, 0]
        rows["view"] += [v] * len(scores)
        rows["mask"] += list(range(len(scores)))
        rows["score"] += [float(s) for s in scores]
    ctx.session.save_table("score", "scores", {k: np.asarray(v) for k, v in rows.items()})
    ctx.memo["scores"] = rows
    return {"scored_masks": len(rows["score"]), "max_score": max(rows["score"], default=None)}


def load_scores(ctx: RunContext) -> dict:
    return ctx.remember("scores", lambda: ctx.session.load_table("score", "scores"))


def mask_scores_by_view(ctx: RunContext) -> list[np.ndarray]:
    table = load_scores(ctx)
    out = []
    for v in range(ctx.params.n_views):
        sel = np.asarray(table["view"]) == v
        order = np.argsort(np.asarray(table["mask"])[sel])
        out.append(np.asarray(table["score"], dtype=np.float64)[sel][order])
    return out


def fuse_from(ctx: RunContext, masks_override: dict | None = None):
    """Eq. (3)–(4) from the stored views, masks and scores (masks_override: view → mask)."""
    from ovgrasp_studio.grounding.fusion import fuse

    views, masks = load_views(ctx), load_masks(ctx)
    return fuse(views, [m.masks for m in masks], mask_scores_by_view(ctx), num_points=len(cloud(ctx).points),
                overrides=masks_override)


def run_fuse(ctx: RunContext) -> dict:
    started = time.perf_counter()
    result = fuse_from(ctx, corrections(ctx))
    ctx.session.save_array("fuse", "point_scores", result.point_scores.astype(np.float32))
    ctx.session.save_array("fuse", "point_view", result.point_view.astype(np.int32))
    ctx.session.save_json("fuse", "best_masks", result.best_masks_record())
    ctx.time("fuse", started)
    finite = np.isfinite(result.point_scores)
    return {"covered_points": int(finite.sum()),
            "view_scores": [b["score"] for b in result.best_masks_record()["views"]]}


def corrections(ctx: RunContext) -> dict | None:
    """Mask corrections recorded as annotations: the latest one per view wins."""
    latest: dict[int, np.ndarray] = {}
    for note in ctx.session.annotations("mask_correction"):
        data = note["data"]
        latest[int(data["view"])] = ctx.session.load_array("corrections", data["mask_file"])
    return latest or None
