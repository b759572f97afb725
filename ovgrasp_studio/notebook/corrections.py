"""Grounding-mask corrections of a session: preview, apply, revert, export.

    preview(live, view, mask)            → what Eq. (3)–(9) would give with this mask (nothing written)
    apply_mask(session_id, view, mask)   → stages/corrections/<name>.npy + an append-only
                                           "mask_correction" annotation, then run.resume re-runs
                                           fuse → rank → judge (the fuse hash covers corrections)
    mark_not_visible(session_id, view)   → the same for "this view does not see the part": fusion
                                           leaves the view out (its mask file is all False)
    revert_last(session_id, view)        → a new annotation restoring the view's previous mask
                                           (an earlier correction, or back to m_v* and s_v*)
    export_png(...), export_coco(...)    → corrected masks as PNGs and as COCO RLE (inside the store,
                                           e.g. the default <session>/exports, written only through
                                           real folders: safepath)

Annotations are never rewritten or deleted: a revert is one more annotation. A correction is
refused (nothing written) when the mask is empty (say "not visible" instead) or the wrong size,
when it swallows the background (notebook/mask_guard.py) and the caller has not confirmed it,
or when the session is not complete or another process holds it.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from ovgrasp_studio import atomic, safepath
from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.notebook.mask_guard import background_warning
from ovgrasp_studio.pipeline import evaluation, semantic
from ovgrasp_studio.pipeline.files import StageFiles, latest_mask_files
from ovgrasp_studio.pipeline.wording import held_words
from ovgrasp_studio.session import SessionStore


# --- reading ----------------------------------------------------------------------------
def original_mask(ctx, view: int) -> np.ndarray:
    """m_v* as segmentation and scoring chose it: argmax_k s_{v,k} (Sec. III-B.2)."""
    masks = ctx.files.masks(view).masks
    scores = ctx.files.mask_scores().by_view(ctx.params.n_views)[view]
    if not len(masks) or not len(scores):
        h, w = ctx.files.views()[view].size
        return np.zeros((h, w), bool)
    return np.asarray(masks[int(np.argmax(scores))], bool)


def current_mask(ctx, view: int) -> np.ndarray:
    """The mask fusion uses for ``view`` now: the latest correction (all False for a view marked
    as not seeing the part), else m_v*."""
    latest = ctx.files.correction_masks()
    return np.asarray(latest[view], bool) if view in latest else original_mask(ctx, view)


def marked_not_visible(ctx, view: int) -> bool:
    """The correction in force for ``view`` says it does not see the part."""
    c = ctx.files.corrections().get(view)
    return c is not None and c.not_visible


def fusion_inputs(ctx):
    """FusionInputs of the session as stored, with its recorded corrections (as the fuse stage builds them)."""
    return ctx.remember("studio_fusion_inputs", lambda: semantic.fusion_inputs(ctx, semantic.view_corrections(ctx)))


def _grounding(ctx, in_target: np.ndarray) -> dict:
    """P_target against the ground-truth part (the judge's definition; evaluation only)."""
    pc = ctx.files.cloud()
    if not in_target.any():
        return {"ok": False, "precision": 0.0, "reason": "P_target is empty"}
    if pc.part_id is None:
        return {"ok": None, "precision": None, "reason": "no ground truth"}
    names = ctx.files.part_names()
    part = ctx.files.target()["part"]
    on_part = pc.part_id == names.index(part) if part in names else (
        pc.object_id == 0 if pc.object_id is not None else np.ones(len(in_target), bool))
    precision = float(np.count_nonzero(in_target & on_part) / np.count_nonzero(in_target))
    ok = precision >= evaluation.GROUNDING_MIN_PRECISION
    return {"ok": ok, "precision": precision,
            "reason": None if ok else f"only {precision:.0%} of P_target lies on the {part}"}


def preview(live, view: int, mask: np.ndarray | None, params=None, *, not_visible: bool = False) -> dict:
    """Fuse (Eq. 3–4) with ``mask`` for ``view`` (or with the view left out: ``not_visible``),
    rank (Eq. 5–9) and look up g*'s cached outcome. Nothing is written; the pipeline does the
    same on apply."""
    from ovgrasp_studio.grounding.fusion import apply_correction, fuse
    from ovgrasp_studio.pipeline.evaluation import rank_session
    from ovgrasp_studio.ranking import build_cache

    ctx = live.ctx
    params = params or live.params.ranking
    inputs = fusion_inputs(ctx)
    base = ctx.remember("studio_fusion_base", lambda: fuse(inputs, params.tau_s))
    result = (apply_correction(base, view, not_visible=True, tau_s=params.tau_s) if not_visible
              else apply_correction(base, view, mask=np.asarray(mask, bool), tau_s=params.tau_s))
    scores = result.point_score.astype(np.float64)
    files = ctx.files
    cache = build_cache(files.cloud().points, files.poses(), scores, contact_dist=files.contacts())
    ranking = rank_session(ctx, params, cache, files.q_geo(), scores)
    grounding = _grounding(ctx, scores > params.tau_s)
    best = ranking.best
    out = {"point_scores": scores, "target_size": int(np.count_nonzero(scores > params.tau_s)), "best": best,
           "ranking": ranking, "grounding": grounding, "failure": ranking.failure, "fusion_status": result.status,
           "fusion_reason": result.reason}
    outcomes = live.outcomes
    if best is None:
        out |= {"failure_type": "grounding_miss", "success": False, "semantic_ok": False, "reason": ranking.failure,
                "outcome": f"no grasp chosen: {ranking.failure}"}
    elif outcomes is None:
        out |= {"failure_type": "unjudged", "success": None, "semantic_ok": None, "reason": "not simulated",
                "outcome": "not simulated"}
    else:
        o = outcomes[best]
        semantic_ok = bool(live.alignment["semantic_ok"][best]) if live.alignment is not None else None
        out |= {"failure_type": live.failure_type(best, bool(grounding["ok"])), "success": bool(o["success"]),
                "semantic_ok": semantic_ok, "reason": o["reason"],
                "outcome": held_words(bool(o["success"]), o["reason"], semantic_ok, live.target_part)}
    return out


# --- writing ----------------------------------------------------------------------------
def check_mask(mask, shape: tuple[int, int]) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.shape != tuple(shape):
        raise InvalidInputError(f"a corrected mask must be {tuple(shape)} (the view's size), got {mask.shape}",
                                hint="draw the mask on the view's own image")
    if mask.dtype != bool:
        if not np.isin(np.unique(mask), (0, 1)).all():
            raise InvalidInputError("a corrected mask must be boolean (or 0/1)", hint="threshold it first")
        mask = mask.astype(bool)
    if not mask.any():
        raise InvalidInputError("the corrected mask is empty: nothing was recorded",
                                hint="select a SAM mask, add a positive point or paint the region first; if the "
                                     "view does not see the part, mark it 'not visible' instead")
    return mask


def _record(session_id: str, view: int, mask: np.ndarray | None, reason: str, details: dict, store_root,
            not_visible: bool = False, confirm_background: bool = False) -> dict:
    """Append the annotation (and the mask file); ``mask=None`` records a revert to m_v*,
    ``not_visible`` a view that does not see the part (an all-False mask file)."""
    store = SessionStore(store_root)
    session = store.open(session_id, write=True)        # SessionBusyError while a run writes it
    try:
        if session.status != "complete":
            raise OvgraspError(f"session {session_id} is {session.status}, not complete: nothing was recorded",
                               hint=f"finish it first: ovgrasp-studio run --resume {session_id}")
        files = StageFiles(session)
        views = files.view_arrays()
        n_views = len(views["index"])
        if not isinstance(view, (int, np.integer)) or not 0 <= view < n_views:
            raise InvalidInputError(f"view {view!r} out of range: the session has {n_views} views")
        if not_visible:
            mask, details = np.zeros(views["index"].shape[1:], bool), details | {"not_visible": True}
        elif mask is not None:
            mask = check_mask(mask, views["index"].shape[1:])
            warning = background_warning(mask, views["index"][view] >= 0)
            if warning and not confirm_background:
                raise InvalidInputError(f"{warning}: nothing was recorded",
                                        hint="check the mask; to keep it anyway, confirm it (the editor's "
                                             "'keep this mask' button, or confirm_background=True)")
            if warning:
                details = details | {"background_confirmed": warning}
        before = verdict_in_force(session, files)
        note, name = files.write_correction(view, mask, details | ({"before": before} if before else {}), reason)
    finally:
        session.close()
    return {"annotation": note.name, "mask_file": name}


def verdict_in_force(session, files) -> dict | None:
    """g*'s verdict as the session holds it now (its index summary, else the judge's record), in
    the studio's words: kept with a correction as its "before" (the report shows before → after)."""
    from ovgrasp_studio.pipeline.wording import verdict_words

    summary = ((session.manifest.get("index_summary") or {}).get("verdicts") or {}).get("as run")
    if isinstance(summary, dict) and summary.get("failure_type"):
        return {k: summary.get(k) for k in ("best", "failure_type", "words")}
    verdict = files.verdict()
    if not verdict:
        return None
    part = (files.target(required=False) or {}).get("part")
    return {"best": verdict.get("best"), "failure_type": verdict.get("failure_type"),
            "words": verdict_words(verdict, part)}


def apply_mask(session_id: str, view: int, mask: np.ndarray, *, reason: str = "", details: dict | None = None,
               store_root=None, rerun=None, confirm_background: bool = False) -> dict:
    """Record the correction, then re-run the pipeline from fuse (``rerun``: run.resume by default).

    A mask that swallows the background is refused unless ``confirm_background``. If the
    re-run fails, the correction stays recorded and the error says how to retry."""
    if mask is None:
        raise InvalidInputError("no mask given", hint="pass a boolean mask of the view's size (revert_last undoes one)")
    return _record_and_rerun(session_id, view, mask, reason, details or {}, store_root, rerun,
                             confirm_background=confirm_background)


def mark_not_visible(session_id: str, view: int, *, reason: str = "", details: dict | None = None,
                     store_root=None, rerun=None) -> dict:
    """Record that ``view`` does not see the part, then re-run from fuse: fusion leaves the view
    out, and ranking and judging follow as for any correction."""
    return _record_and_rerun(session_id, view, None, reason, details or {}, store_root, rerun, not_visible=True)


def _record_and_rerun(session_id, view, mask, reason, details, store_root, rerun, **how) -> dict:
    from ovgrasp_studio.pipeline.run import resume

    record = _record(session_id, view, mask, reason, details, store_root, **how)
    try:
        record["result"] = (rerun or resume)(session_id, store_root=store_root, progress=False)
    except OvgraspError as exc:
        raise OvgraspError(f"the correction was recorded ({record['annotation']}) but re-running the pipeline "
                           f"failed: {exc.message}", hint=f"retry with `ovgrasp-studio run --resume {session_id}`"
                           + (f"; {exc.hint}" if exc.hint else "")) from None
    return record


def revert_last(session_id: str, view: int, *, reason: str = "revert", store_root=None, rerun=None) -> dict:
    """Undo the view's latest applied correction with one more annotation that restores the mask
    before it (an earlier correction, or m_v*). Earlier annotations stay as they are."""
    from ovgrasp_studio.pipeline.sessions import open_live

    live = open_live(session_id, store_root)
    notes = live.files.correction_notes(view)
    if not notes:
        raise InvalidInputError(f"view {view} of {session_id} has no correction to revert")
    earlier = [n for n in notes[:-1] if n["data"].get("mask_file") == latest_mask_files(notes[:-1]).get(view)]
    previous = earlier[-1] if earlier else None
    details = {"revert_of": notes[-1]["file"]}
    if previous is not None and previous["data"].get("not_visible"):
        return _record_and_rerun(session_id, view, None, reason, details, store_root, rerun, not_visible=True)
    mask = None if previous is None else live.files.correction_mask(previous["data"]["mask_file"])
    # the mask was kept once already: a revert to it needs no second confirmation
    return _record_and_rerun(session_id, view, mask, reason, details, store_root, rerun, confirm_background=True)


# --- exporting ------------------------------------------------------------------------


def _sessions(session_ids, store_root):
    ids = [session_ids] if isinstance(session_ids, str) else list(session_ids)
    store = SessionStore(store_root)
    return [store.open(i) for i in ids]


def export_png(session_ids, folder, *, store_root=None) -> list[Path]:
    """<folder>/<session>_view<v>.png (the view) and ..._mask.png (0/255) per corrected view."""
    from ovgrasp_studio.report.figures import png_bytes

    folder = Path(os.path.abspath(folder))
    root = safepath.root_for(folder, SessionStore(store_root).root)     # in the store: never through a link
    written = []
    for session in _sessions(session_ids, store_root):
        files = StageFiles(session)
        views = files.view_arrays()
        for v, (mask, _note) in ((v, (c.mask, c.annotation)) for v, c in files.corrections().items()):
            for suffix, image in (("", views["rgb"][v]), ("_mask", mask)):
                path = folder / f"{session.id}_view{v}{suffix}.png"
                atomic.write_bytes(path, png_bytes(image), root=root)
                written.append(path)
    return written


def export_coco(session_ids, path, *, store_root=None) -> Path:
    """A COCO instance-segmentation file of the corrected masks (RLE), with the view images
    written beside it, one category per asked-for part: a grounding dataset."""
    from ovgrasp_studio.notebook import rle
    from ovgrasp_studio.report.figures import png_bytes

    path = Path(os.path.abspath(path))
    root = safepath.root_for(path, SessionStore(store_root).root)       # in the store: never through a link
    images, annotations, categories = [], [], {}
    for session in _sessions(session_ids, store_root):
        files = StageFiles(session)
        views, target = files.view_arrays(), files.target()
        name = target.get("part") or target.get("object") or "target"
        cat = categories.setdefault(name, {"id": len(categories) + 1, "name": name})
        fixed = {v: c for v, c in files.corrections().items() if not c.not_visible}   # COCO has no "absent"
        for v, (mask, note) in sorted((v, (c.mask, c.annotation)) for v, c in fixed.items()):
            file_name = f"{session.id}_view{v}.png"
            atomic.write_bytes(path.parent / file_name, png_bytes(views["rgb"][v]), root=root)
            image_id = len(images) + 1
            h, w = mask.shape
            images.append({"id": image_id, "file_name": file_name, "height": int(h), "width": int(w),
                           "session": session.id, "view": int(v),
                           "instruction": session.manifest["inputs"].get("instruction"), "prompt": target.get("prompt")})
            annotations.append({"id": len(annotations) + 1, "image_id": image_id, "category_id": cat["id"],
                                "segmentation": rle.encode(mask), "area": rle.area(mask), "bbox": rle.bbox(mask),
                                "iscrowd": 0, "annotation_file": note["file"], "time": note["time"],
                                "reason": note["reason"]})
    if not annotations:
        raise InvalidInputError("no corrected masks to export", hint="apply a correction in the mask editor first")
    atomic.write_text(path, json.dumps({"info": {"description": "ovgrasp-studio corrected grounding masks",
                                                 "date_created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())},
                                        "images": images, "annotations": annotations,
                                        "categories": list(categories.values())}, indent=1), root=root)
    return path
