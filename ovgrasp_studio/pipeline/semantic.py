"""Branch B as stages: parse → views → segment → score → fuse (Sec. III-B).

Files (``stages/<stage>/``):
  parse    target.json            object, part, relation, the prompt the scorer encodes
  views    view_<v>.png, views.npz (rgb, depth, index, K, world_to_camera, angles per view)
  segment  masks_<v>.npz          SAM proposals of view v (masks, predicted_iou, stability, prompts, segment)
  score    scores.parquet         one row per (view, mask): s_{v,k} of Eq. (2)
  fuse     point_scores.npy       S(p) of Eq. (4), −inf where no view's best mask covers p
           point_view.npy         the view whose s_v* gave S(p) (−1 for none)
           best_masks.json        {"views": [{view, mask (m_v*; None: none or by hand), score (s_v*), status,
                                  corrected}], tau_s, lift, status, reason, corrections}
tau_s is applied at ranking time, so sliding it never re-runs SAM or the scorer.
Every file is read and written through pipeline/files (``ctx.files``), older layouts included;
the hand corrections fuse applies are "mask_correction" annotations (StageFiles.corrections).
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.pipeline.graph import RunContext


def run_parse(ctx: RunContext) -> dict:
    from ovgrasp_studio.grounding.instruction import part_prompt

    target = ctx.models.parser().parse(ctx.inputs["instruction"])
    record = target.to_dict() | {"prompt": part_prompt(target)}
    obj_category = ctx.inputs.get("category")
    if obj_category and target.object != obj_category:
        record["warning"] = (f"the instruction names a {target.object}, the scene holds a {obj_category}; "
                             "grounding will look for the named part anyway")
    ctx.files.write_target(record)
    return {"object": target.object, "part": target.part, "prompt": record["prompt"]}


def run_views(ctx: RunContext) -> dict:
    from ovgrasp_studio.grounding.views import render_views

    pc = ctx.files.cloud()
    views = render_views(pc.points, pc.colors, n_views=ctx.params.n_views, image_size=ctx.params.view_size)
    ctx.files.write_views(views)
    return {"views": len(views), "size": list(views[0].size)}


def run_segment(ctx: RunContext) -> dict:
    from ovgrasp_studio.grounding.proposals import with_geometry_proposals
    from ovgrasp_studio.grounding.sam import segment_views_everything, segment_views_fast
    from ovgrasp_studio.pipeline.sam_embeddings import kept_in

    views, sam, points = ctx.files.views(), ctx.models.sam(ctx.params), ctx.files.cloud().points
    with kept_in(sam, ctx.session, keep=ctx.memo.get("keep_sam_embeddings", True)), \
            ctx.bar(len(views), "SAM", "view") as bar:
        if ctx.params.sam_mode == "fast":
            per_view = segment_views_fast(sam, views, points, progress=bar)
        else:
            per_view = segment_views_everything(sam, views, progress=bar)
    per_view = with_geometry_proposals(per_view, views, points, ctx.params.top_band_m, ctx.params.waist)
    ctx.files.write_masks(per_view)
    counts = [len(m) for m in per_view]
    if sum(counts) == 0:
        raise OvgraspError("SAM found no mask in any view", hint="check the cloud's colors and density, "
                           "or try --sam-mode everything")
    return {"masks_per_view": counts}


def run_score(ctx: RunContext) -> dict:
    from ovgrasp_studio.grounding.familiarity import familiarity
    from ovgrasp_studio.grounding.instruction import TargetPhrase, part_prompt
    from ovgrasp_studio.grounding.scorer import score_views

    scorer = ctx.models.scorer(ctx.params)
    target = TargetPhrase.from_dict(ctx.files.target())
    per_view = score_views(scorer, target, ctx.files.views(),
                           ctx.files.all_masks(ctx.params.n_views))   # Eq. (2), prompt ensemble
    scores = ctx.files.write_mask_scores(per_view)
    known = familiarity(scorer, part_prompt(target))          # does the scorer know this phrase at all?
    return {"scored_masks": len(scores), "max_score": max(scores.score.tolist(), default=None),
            "familiarity": known}


def mask_scores_by_view(ctx: RunContext) -> list[np.ndarray]:
    return ctx.files.mask_scores().by_view(ctx.params.n_views)


def view_corrections(ctx: RunContext) -> tuple:
    """The hand corrections in force, as fusion takes them: a corrected mask is trusted at
    fusion.CORRECTED_SCORE; a view marked as not seeing the part is left out of fusion."""
    from ovgrasp_studio.grounding.fusion import CORRECTED_SCORE, NO_MASK, NOT_VISIBLE, ViewCorrection

    out = []
    for v, c in sorted(ctx.files.corrections().items()):
        if c.not_visible:
            out.append(ViewCorrection(view=int(v), kind=NOT_VISIBLE, mask=np.zeros_like(c.mask, bool),
                                      score=float("nan"), mask_id=NO_MASK))
        else:
            out.append(ViewCorrection(view=int(v), kind="mask", mask=np.asarray(c.mask, bool), score=CORRECTED_SCORE))
    return tuple(out)


def fusion_inputs(ctx: RunContext, corrections: tuple = ()):
    """FusionInputs from the stored cloud, views, masks and scores, with ``corrections``."""
    from ovgrasp_studio.grounding.fusion import FusionInputs

    views, masks = ctx.files.views(), ctx.files.all_masks(ctx.params.n_views)
    return FusionInputs(points=ctx.files.cloud().points, views=tuple(views), masks=tuple(m.masks for m in masks),
                        scores=tuple(mask_scores_by_view(ctx)), corrections=tuple(corrections))


def fuse_from(ctx: RunContext, corrections: tuple = ()):
    """Eq. (3)–(4) from the stored views, masks and scores with ``corrections`` (fusion.ViewCorrection)."""
    from ovgrasp_studio.grounding.fusion import fuse

    return fuse(fusion_inputs(ctx, corrections), tau_s=ctx.params.tau_s)


def run_fuse(ctx: RunContext) -> dict:
    result = fuse_from(ctx, view_corrections(ctx))
    ctx.files.write_fusion(result)
    return {"covered_points": int(np.isfinite(result.point_score).sum()), "target_points": result.n_target,
            "status": result.status, "reason": result.reason}
