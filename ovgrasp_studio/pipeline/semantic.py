"""Branch B as stages: parse → views → segment → score → fuse (Sec. III-B).

Files (``stages/<stage>/``):
  parse    target.json            object, part, relation, the prompt the scorer encodes
  views    view_<v>.png, views.npz (rgb, depth, index, K, world_to_camera, angles per view)
  segment  masks_<v>.npz          SAM proposals of view v (masks, predicted_iou, stability, prompts, segment)
  score    scores.parquet         one row per (view, mask): s_{v,k} of Eq. (2)
  fuse     point_scores.npy       S(p) of Eq. (4), −inf where no view's best mask covers p
           point_view.npy         the view whose s_v* gave S(p) (−1 for none)
           best_masks.json        {"views": [{view, mask (m_v*, None, −2 = by hand), score (s_v*), status,
                                  corrected}], tau_s, lift, status, reason, corrections}
tau_s is applied at ranking time, so sliding it never re-runs SAM or the scorer.
"""

from __future__ import annotations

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
    from ovgrasp_studio.grounding.proposals import with_geometry_proposals
    from ovgrasp_studio.grounding.sam import segment_views_everything, segment_views_fast
    from ovgrasp_studio.pipeline.sam_embeddings import kept_in

    views, sam, points = load_views(ctx), ctx.models.sam(ctx.params), cloud(ctx).points
    with kept_in(sam, ctx.session, keep=ctx.memo.get("keep_sam_embeddings", True)):
        if ctx.params.sam_mode == "fast":
            per_view = segment_views_fast(sam, views, points)
        else:
            per_view = segment_views_everything(sam, views)
    per_view = with_geometry_proposals(per_view, views, points, ctx.params.top_band_m, ctx.params.waist)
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
    from ovgrasp_studio.grounding.instruction import TargetPhrase
    from ovgrasp_studio.grounding.scorer import score_views

    scorer = ctx.models.scorer(ctx.params)
    target = TargetPhrase.from_dict(load_target(ctx))
    per_view = score_views(scorer, target, load_views(ctx), load_masks(ctx))   # Eq. (2), prompt ensemble
    rows = {"view": [], "mask": [], "score": []}
    for v, scores in enumerate(per_view):
        rows["view"] += [v] * len(scores)
        rows["mask"] += list(range(len(scores)))
        rows["score"] += [float(x) for x in scores]
    ctx.session.save_table("score", "scores", {"view": np.asarray(rows["view"], np.int32),
                                               "mask": np.asarray(rows["mask"], np.int32),
                                               "score": np.asarray(rows["score"], np.float32)})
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
    """Eq. (3)–(4) from the stored views, masks and scores; masks_override: {view: (H,W) bool}
    replaces that view's chosen mask (a hand correction, trusted at fusion.CORRECTED_SCORE)."""
    from ovgrasp_studio.grounding.fusion import CORRECTED_SCORE, FusionInputs, ViewCorrection, fuse

    views, masks = load_views(ctx), load_masks(ctx)
    fixes = tuple(ViewCorrection(view=int(v), kind="mask", mask=np.asarray(m, bool), score=CORRECTED_SCORE)
                  for v, m in sorted((masks_override or {}).items()))
    inputs = FusionInputs(points=cloud(ctx).points, views=tuple(views), masks=tuple(m.masks for m in masks),
                          scores=tuple(mask_scores_by_view(ctx)), corrections=fixes)
    return fuse(inputs, tau_s=ctx.params.tau_s)


def best_masks_record(result) -> dict:
    """fuse/best_masks.json: per view m_v* (None, or −2 for a hand-made mask) and s_v*."""
    views = [{"view": v, "mask": int(c) if c >= 0 else None, "score": None if not np.isfinite(s) else float(s),
              "status": status, "corrected": bool(fixed)}
             for v, (c, s, status, fixed) in enumerate(zip(result.chosen, result.view_scores, result.view_status,
                                                           result.corrected))]
    return {"views": views, "tau_s": result.tau_s, "lift": result.lift, "status": result.status,
            "reason": result.reason, "corrections": result.corrections}


def run_fuse(ctx: RunContext) -> dict:
    result = fuse_from(ctx, corrections(ctx))
    ctx.session.save_array("fuse", "point_scores", result.point_score.astype(np.float32))
    ctx.session.save_array("fuse", "point_view", result.source_view.astype(np.int32))
    ctx.session.save_json("fuse", "best_masks", best_masks_record(result))
    return {"covered_points": int(np.isfinite(result.point_score).sum()), "target_points": result.n_target,
            "status": result.status, "reason": result.reason}


def corrections(ctx: RunContext) -> dict | None:
    """Mask corrections recorded as annotations: the latest one per view wins; a ``revert``
    annotation (no mask) gives the view back its automatic mask m_v* and score s_v*."""
    latest: dict[int, np.ndarray] = {}
    for note in ctx.session.annotations("mask_correction"):
        data = note["data"]
        if data.get("revert"):
            latest.pop(int(data["view"]), None)
        else:
            latest[int(data["view"])] = ctx.session.load_array("corrections", data["mask_file"])
    return latest or None
