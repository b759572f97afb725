"""Branch B in the recording: per view the rendered image, all SAM masks named by their CLIP
score, the chosen mask m_v*; in 3D the fused S(p) as colours and P_target (Eq. 2–4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

from ovgrasp_studio.grounding.mask_sources import PROPOSAL_NAMES
from ovgrasp_studio.recording import colors
from ovgrasp_studio.recording.data import SessionData
from ovgrasp_studio.recording.log_scene import point_radius

MASK_OPACITY = 0.45
CHOSEN_OPACITY = 0.7
TARGET_RADIUS_SCALE = 1.6     # P_target drawn a little larger so it stays on top of S(p)


@dataclass(frozen=True)
class ChosenMask:
    """m_v* of one view: the mask fusion lifted to 3D (Eq. 3), with where it came from."""

    mask: np.ndarray            # (H, W) bool
    index: int | None           # into the view's SAM masks; None for a hand-made correction
    score: float | None         # s_v*
    corrected: bool


def mask_scores(data: SessionData, view: int, count: int) -> np.ndarray:
    """s_{v,k} for the view's masks in mask order; NaN where the score stage has none."""
    if not data.session.has("score", "scores.parquet") or data.session.stage_status("score") != "complete":
        return np.full(count, np.nan)
    return data.files.mask_scores().of_view(view, count)


def chosen_mask(data: SessionData, view: int, masks: np.ndarray, scores: np.ndarray) -> ChosenMask | None:
    """m_v*: a hand correction if there is one, else fusion's record, else argmax_k s_{v,k} (Eq. 2)."""
    corrected = data.files.corrections().get(view)
    best = data.files.best_masks() if data.session.stage_status("fuse") == "complete" else None
    entry = best.entry(view) if best is not None else None
    score = entry.score if entry is not None else None
    if corrected is not None:
        return ChosenMask(corrected.mask, None, score, True)
    index = entry.mask if entry is not None else None
    if index is None and len(masks) and np.isfinite(scores).any():
        index = int(np.nanargmax(scores))
    if index is None or not 0 <= index < len(masks):
        return None
    return ChosenMask(masks[index], index, score if score is not None else float(scores[index]), False)


def class_dtype(num_masks: int):
    """uint8 class ids while they fit (0 = none, 1..M masks, M + 1 = m_v*), else uint16."""
    return np.uint8 if num_masks + 2 <= 255 else np.uint16


def label_image(masks: np.ndarray) -> np.ndarray:
    """All (overlapping) masks in one class-id image: mask k → k + 1, larger masks painted first
    so the small parts SAM found stay visible on top of the whole object."""
    m = len(masks)
    out = np.zeros(masks.shape[1:], dtype=class_dtype(m))
    for k in np.argsort(-masks.reshape(m, -1).sum(axis=1), kind="stable"):
        out[masks[k]] = k + 1
    return out


def annotation_context(scores: np.ndarray, chosen: ChosenMask | None,
                       segments: np.ndarray | None = None) -> rr.AnnotationContext:
    palette = colors.distinct(len(scores))
    infos = [rr.AnnotationInfo(0, "no mask", (0, 0, 0, 0))]
    for k, s in enumerate(scores):
        segment = None if segments is None or k >= len(segments) else int(segments[k])
        infos.append(rr.AnnotationInfo(k + 1, mask_label(k, float(s), segment), tuple(int(c) for c in palette[k])))
    if chosen is not None:
        infos.append(rr.AnnotationInfo(len(scores) + 1, chosen_label(chosen), colors.CHOSEN_MASK))
    return rr.AnnotationContext(infos)


def mask_label(k: int, score: float, segment: int | None = None) -> str:
    """"mask k: s=…", naming a geometric proposal (grounding.proposals) as not SAM's."""
    source = f" ({PROPOSAL_NAMES[segment]}, not SAM)" if segment in PROPOSAL_NAMES else ""
    return f"mask {k}{source}" + (f": s={score:.3f}" if np.isfinite(score) else ": not scored")


def chosen_label(chosen: ChosenMask) -> str:
    which = "hand-corrected" if chosen.corrected else f"mask {chosen.index}"
    return f"m_v* = {which}" + (f", s={chosen.score:.3f}" if chosen.score is not None else "")


def _box(mask: np.ndarray) -> list[float] | None:
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not len(rows):
        return None
    return [float(cols[0]), float(rows[0]), float(cols[-1] + 1), float(rows[-1] + 1)]


def log_view(rec: rr.RecordingStream, data: SessionData, view: int) -> ChosenMask | None:
    root = f"/views/{view}"
    image = data.files.view_png(view)
    if image is not None:
        rec.log(f"{root}/image", rr.EncodedImage(contents=image, media_type="image/png"), static=True)
    if not data.ready("segment", f"masks_{view}.npz", what=f"SAM masks of view {view}"):
        return None
    proposals = data.files.masks(view)
    masks = proposals.masks
    scores = mask_scores(data, view, len(masks))
    chosen = chosen_mask(data, view, masks, scores)
    rec.log(root, annotation_context(scores, chosen, proposals.segment), static=True)
    if len(masks):
        rec.log(f"{root}/masks", rr.SegmentationImage(label_image(masks), opacity=MASK_OPACITY, draw_order=1.0),
                static=True)
        prompts = np.asarray(proposals.prompts, np.float32).reshape(-1, 2)
        if len(prompts) == len(masks):
            rec.log(f"{root}/prompts", rr.Points2D(prompts, class_ids=np.arange(1, len(masks) + 1), radii=1.5,
                                                   show_labels=False, draw_order=3.0), static=True)
    if chosen is not None:
        rec.log(f"{root}/chosen", rr.SegmentationImage(np.where(chosen.mask, len(masks) + 1, 0).astype(class_dtype(len(masks))),
                                                       opacity=CHOSEN_OPACITY, draw_order=2.0), static=True)
        box = _box(chosen.mask)
        if box is not None:
            rec.log(f"{root}/chosen_box", rr.Boxes2D(array=box, array_format=rr.Box2DFormat.XYXY,
                                                     labels=[chosen_label(chosen)], colors=[colors.CHOSEN_MASK],
                                                     draw_order=4.0), static=True)
    return chosen


def log_views(rec: rr.RecordingStream, data: SessionData) -> list[ChosenMask | None]:
    if not data.ready("views", "views.npz", what="the rendered views"):
        return []
    return [log_view(rec, data, v) for v in range(data.files.n_views())]


def point_score_colors(scores: np.ndarray) -> np.ndarray:
    """S(p) through a colormap over its finite range; points in no chosen mask gray."""
    out = np.tile(np.array(colors.NO_SCORE, np.uint8), (len(scores), 1))
    finite = np.isfinite(scores)
    out[finite] = colors.colormap(scores[finite])
    return out


def target_mask(scores: np.ndarray, tau_s: float) -> np.ndarray:
    """P_target of Eq. (4): S(p) > tau_s (−inf never passes)."""
    return np.isfinite(scores) & (scores > tau_s)


def log_point_scores(rec: rr.RecordingStream, data: SessionData) -> None:
    if not (data.ready(data.files.cloud_stage(), "points.npy") and data.ready("fuse", "point_scores.npy", what="S(p) and P_target")):
        return
    points, scores = data.files.points(), data.files.point_scores()
    radius = data.cached("radius", lambda: point_radius(points))
    finite = scores[np.isfinite(scores)]
    label = (f"S(p) in [{finite.min():.3f}, {finite.max():.3f}] on {len(finite)} of {len(scores)} points"
             if len(finite) else "S(p): no point lies in any chosen mask")
    rec.log("/world/grounding/scores", rr.Points3D(points, colors=point_score_colors(scores), radii=radius),
            static=True)
    rec.log("/world/grounding/scores", rr.AnyValues(description=label), static=True)
    log_target(rec, "/world/grounding/target", points, scores, float(data.params["tau_s"]), radius)


def log_target(rec: rr.RecordingStream, path: str, points: np.ndarray, scores: np.ndarray, tau_s: float,
               radius: float) -> None:
    inside = target_mask(scores, tau_s)
    rec.log(path, rr.Points3D(points[inside], colors=colors.TARGET, radii=TARGET_RADIUS_SCALE * radius),
            static=True)
    rec.log(path, rr.AnyValues(description=f"P_target: {int(inside.sum())} points with S(p) > tau_s = {tau_s:g}"),
            static=True)

