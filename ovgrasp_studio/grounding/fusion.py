"""2D → 3D fusion, Eq. (3)–(4) of the paper, and hand corrections of a view's mask.

Per view v the best mask m_v* = argmax_k s_{v,k} and its score s_v* (Eq. 2 scores from a
scorer). Lifting (Eq. 3): P_target,v = the points of P whose projection into view v falls
inside m_v*. Two readings, chosen by ``lift``:

- ``"project"``: the paper's words: every point of P is projected, so a point hidden behind
  the masked surface (the far wall of a mug behind its handle) counts too;
- ``"visible"`` (default): only points the view sees, i.e. within 3 point spacings of the
  view's z-buffer at their pixel (View.visible; every point that won a pixel of the index map
  is visible). The benchmark (benchmarks/results/grounding.md) measures both; occluded points
  leak into the mask's part with ``"project"``.

Fusion: S(p) = max over the views with p ∈ P_target,v of s_v*; a point in no view's chosen
mask has S(p) = -inf. Eq. (4): P_target = {p : S(p) > tau_s}. tau_s is on the scorer's raw
cosine (each scorer states its default, ``Scorer.default_tau_s``; docs/scorer.md).

Everything needed to explain a point is kept: the per-view, per-mask scores, the chosen mask
per view, P_target,v per view, and for each point the view and mask that gave its score.
Changing tau_s re-thresholds S only (``FusionResult.with_tau``: no projection, no scoring).

Failures are results, not exceptions: an empty P_target has ``status == "failed"`` and a
``reason`` (no mask in any view; every view's best score at or under tau_s; the chosen masks
hold no points), and each view records its own status. ``raise_if_failed()`` turns it into a
GroundingError for callers that cannot go on.

Corrections (``apply_correction``): replace one view's chosen mask by a boolean mask, another
of its SAM masks, or the mask SAM makes from point prompts. A corrected view is trusted: its
s_v* becomes ``CORRECTED_SCORE`` = 1.0 (the largest cosine) unless a score is given. A view
can also be marked ``not_visible`` (it does not see the part): fusion then leaves it out
(no mask, no s_v*, status "not_visible"), so a view that hides the part no longer needs a
mask at all, and an empty mask is never the way to say so.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from ovgrasp_studio.errors import InvalidInputError, OvgraspError

LIFT_MODES = ("visible", "project")
DEFAULT_LIFT = "visible"
CORRECTED_SCORE = 1.0
USER_MASK = -2                     # chosen-mask id of a mask drawn or prompted by hand
NO_MASK = -1

VIEW_OK, VIEW_BELOW_TAU, VIEW_NO_MASKS, VIEW_EMPTY = "ok", "below_tau", "no_masks", "empty_mask"
VIEW_NOT_VISIBLE = "not_visible"   # a hand correction: this view does not see the part
NOT_VISIBLE = "not_visible"        # the ViewCorrection kind that says so


class GroundingError(OvgraspError):
    """Fusion found no target point (see FusionResult.reason)."""


@dataclass(frozen=True, eq=False)
class ViewCorrection:
    """A hand correction of one view's chosen mask (an annotation for the session)."""
    view: int
    kind: str                       # "mask" | "sam_mask" | "points" | "not_visible"
    mask: np.ndarray                # (H, W) bool: the mask that replaces m_v*
    score: float                    # the s_v* the view now has
    mask_id: int = USER_MASK        # index into the view's SAM masks for kind "sam_mask"
    positive: np.ndarray | None = None      # (P, 2) (x, y) clicks for kind "points"
    negative: np.ndarray | None = None
    reason: str = ""
    created: float = field(default_factory=time.time)

    def to_record(self) -> dict:
        """JSON-able description (the mask itself goes next to it as an array/PNG)."""
        rec = {"view": self.view, "kind": self.kind,
               "score": float(self.score) if np.isfinite(self.score) else None, "mask_id": int(self.mask_id),
               "mask_pixels": int(self.mask.sum()), "reason": self.reason, "created": self.created}
        if self.positive is not None:
            rec["positive"] = np.asarray(self.positive).tolist()
            rec["negative"] = np.asarray(self.negative if self.negative is not None else np.zeros((0, 2))).tolist()
        return rec


@dataclass(frozen=True, eq=False)
class FusionInputs:
    """What fusion reads: the cloud, its views, each view's masks and their s_{v,k}, and corrections."""
    points: np.ndarray                          # (N, 3) the cloud the views were rendered from
    views: tuple                                # V grounding.views.View
    masks: tuple[np.ndarray, ...]               # per view (M_v, H, W) bool
    scores: tuple[np.ndarray, ...]              # per view (M_v,) float32 s_{v,k}
    corrections: tuple[ViewCorrection, ...] = ()
    cache: dict = field(default_factory=dict, repr=False)     # per view: projected pixel and visibility of each point

    def __post_init__(self):
        pts = np.asarray(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.isfinite(pts).all():
            raise InvalidInputError(f"fusion needs a finite (N,3) cloud, got {pts.shape}", hint="pass the rendered cloud")
        views, masks, scores = tuple(self.views), tuple(self.masks), tuple(self.scores)
        if not views or len(masks) != len(views) or len(scores) != len(views):
            raise InvalidInputError(f"need one mask set and one score array per view: {len(views)} views, "
                                    f"{len(masks)} mask sets, {len(scores)} score arrays",
                                    hint="segment and score every view (an empty (0,H,W) set for a view without masks)")
        fixed_m, fixed_s = [], []
        for v, (view, m, s) in enumerate(zip(views, masks, scores)):
            m = np.asarray(getattr(m, "masks", m))
            h, w = view.index.shape
            if m.size == 0:
                m = np.zeros((0, h, w), bool)
            if m.ndim != 3 or m.shape[1:] != (h, w):
                raise InvalidInputError(f"view {v}: masks must be (M,{h},{w}), got {m.shape}",
                                        hint="masks come from the same views, at their size")
            s = np.asarray(s, dtype=np.float32).reshape(-1)
            if len(s) != len(m):
                raise InvalidInputError(f"view {v}: {len(m)} masks but {len(s)} scores", hint="score every mask once")
            if not np.isfinite(s).all():
                raise InvalidInputError(f"view {v}: scores contain NaN/inf", hint="check the scorer's output")
            fixed_m.append(m.astype(bool, copy=False))
            fixed_s.append(s)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "views", views)
        object.__setattr__(self, "masks", tuple(fixed_m))
        object.__setattr__(self, "scores", tuple(fixed_s))
        for c in self.corrections:
            if not 0 <= c.view < len(views):
                raise InvalidInputError(f"a correction names view {c.view}, but there are {len(views)} views")

    def lift_cache(self, v: int) -> tuple[np.ndarray, np.ndarray]:
        """(flat pixel of each point or -1 outside the frame, visible flag) for view v (computed once)."""
        if v not in self.cache:
            view = self.views[v]
            uv, _, in_frame = view.project(self.points)
            h, w = view.index.shape
            px = np.rint(uv).astype(np.int64)
            flat = np.where(in_frame, px[:, 1] * w + px[:, 0], -1)
            self.cache[v] = (flat, view.visible(self.points))
        return self.cache[v]

    def correction_for(self, v: int) -> ViewCorrection | None:
        found = [c for c in self.corrections if c.view == v]
        return found[-1] if found else None            # the latest correction of a view wins


def lift_mask(inputs: FusionInputs, v: int, mask: np.ndarray, lift: str = DEFAULT_LIFT) -> np.ndarray:
    """Eq. (3): (N,) bool, the points of P whose pixel in view v lies inside ``mask``."""
    if lift not in LIFT_MODES:
        raise InvalidInputError(f"unknown lift mode {lift!r}", hint=f"use one of {', '.join(LIFT_MODES)}")
    flat, visible = inputs.lift_cache(v)
    inside = np.zeros(len(flat), bool)
    ok = flat >= 0
    inside[ok] = np.asarray(mask, bool).ravel()[flat[ok]]
    return inside & visible if lift == "visible" else inside


@dataclass(frozen=True, eq=False)
class FusionResult:
    tau_s: float
    lift: str
    mask_scores: tuple[np.ndarray, ...]   # per view (M_v,) s_{v,k}
    chosen: np.ndarray                    # (V,) int: m_v* index, NO_MASK, or USER_MASK for a hand-made mask
    view_scores: np.ndarray               # (V,) float32 s_v*; NaN for a view without masks
    view_status: tuple[str, ...]          # per view: ok | below_tau | no_masks | empty_mask
    corrected: np.ndarray                 # (V,) bool: the view's mask was corrected by hand
    members: np.ndarray                   # (V, N) bool: P_target,v
    point_score: np.ndarray               # (N,) float32 S(p); -inf where no chosen mask holds p
    source_view: np.ndarray               # (N,) int16 view that gave S(p); -1 none
    source_mask: np.ndarray               # (N,) int32 that view's chosen mask id; -1 none
    target: np.ndarray                    # (N,) bool P_target (Eq. 4)
    status: str                           # "ok" | "failed"
    reason: str | None
    inputs: FusionInputs = field(repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def n_target(self) -> int:
        return int(self.target.sum())

    @property
    def corrections(self) -> list[dict]:
        return [c.to_record() for c in self.inputs.corrections]

    def with_tau(self, tau_s: float) -> "FusionResult":
        """Re-threshold Eq. (4) at another tau_s: S(p) is reused (milliseconds)."""
        return _finish(self.inputs, float(tau_s), self.lift, self.chosen, self.view_scores, self.corrected,
                       self.members, self.point_score, self.source_view, self.source_mask)

    def raise_if_failed(self) -> "FusionResult":
        if not self.ok:
            raise GroundingError(f"grounding failed: {self.reason}", hint=_failure_hint(self))
        return self

    def explain(self, i: int) -> dict:
        """Why point i is (not) a target point: its S(p), the view and mask behind it, per-view membership."""
        if not 0 <= i < len(self.target):
            raise InvalidInputError(f"point {i} out of range (N = {len(self.target)})")
        v = int(self.source_view[i])
        return {"point": i, "score": float(self.point_score[i]), "tau_s": self.tau_s, "target": bool(self.target[i]),
                "view": v, "mask": int(self.source_mask[i]), "corrected": bool(self.corrected[v]) if v >= 0 else False,
                "in_views": np.flatnonzero(self.members[:, i]).tolist()}

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Flat arrays for an .npz in the session (mask scores concatenated with their offsets)."""
        lengths = np.array([len(s) for s in self.mask_scores], np.int64)
        return {"mask_scores": np.concatenate(self.mask_scores) if len(lengths) else np.zeros(0, np.float32),
                "mask_score_offsets": np.r_[0, np.cumsum(lengths)], "chosen": self.chosen,
                "view_scores": self.view_scores, "corrected": self.corrected, "members": self.members,
                "point_score": self.point_score, "source_view": self.source_view, "source_mask": self.source_mask,
                "target": self.target}

    def to_record(self) -> dict:
        """The small JSON-able part: parameters, statuses, per-view choices."""
        return {"tau_s": self.tau_s, "lift": self.lift, "status": self.status, "reason": self.reason,
                "n_target": self.n_target, "view_status": list(self.view_status),
                "chosen": self.chosen.tolist(),
                "view_scores": [None if not np.isfinite(s) else float(s) for s in self.view_scores],
                "corrections": self.corrections}


def fuse(inputs: FusionInputs, tau_s: float, lift: str = DEFAULT_LIFT) -> FusionResult:
    """Eq. (3)–(4) over every view (see module docstring)."""
    if lift not in LIFT_MODES:
        raise InvalidInputError(f"unknown lift mode {lift!r}", hint=f"use one of {', '.join(LIFT_MODES)}")
    if not np.isfinite(tau_s):
        raise InvalidInputError(f"tau_s must be a finite number, got {tau_s}", hint="e.g. the scorer's default_tau_s")
    n_views, n = len(inputs.views), len(inputs.points)
    chosen = np.full(n_views, NO_MASK, np.int64)
    view_scores = np.full(n_views, np.nan, np.float32)
    corrected = np.zeros(n_views, bool)
    members = np.zeros((n_views, n), bool)
    for v in range(n_views):
        corr = inputs.correction_for(v)
        if corr is not None and corr.kind == NOT_VISIBLE:
            corrected[v] = True                  # left out: no mask, no s_v*, no point of P_target,v
        elif corr is not None:
            chosen[v], view_scores[v], corrected[v] = corr.mask_id, corr.score, True
            members[v] = lift_mask(inputs, v, corr.mask, lift)
        elif len(inputs.scores[v]):
            k = int(np.argmax(inputs.scores[v]))                              # m_v* = argmax_k s_{v,k}
            chosen[v], view_scores[v] = k, inputs.scores[v][k]
            members[v] = lift_mask(inputs, v, inputs.masks[v][k], lift)
    per_view = np.where(members, np.nan_to_num(view_scores, nan=-np.inf)[:, None], -np.inf)
    point_score = per_view.max(axis=0).astype(np.float32)                     # S(p) = max over views holding p
    held = np.isfinite(point_score)
    source_view = np.where(held, per_view.argmax(axis=0), -1).astype(np.int16)
    source_mask = np.where(held, chosen[np.maximum(source_view, 0)], NO_MASK).astype(np.int32)
    return _finish(inputs, float(tau_s), lift, chosen, view_scores, corrected, members, point_score,
                   source_view, source_mask)


def _finish(inputs, tau_s, lift, chosen, view_scores, corrected, members, point_score, source_view,
            source_mask) -> FusionResult:
    target = point_score > tau_s                                              # Eq. (4)
    status = []
    for v in range(len(chosen)):
        corr = inputs.correction_for(v) if corrected[v] else None
        if corr is not None and corr.kind == NOT_VISIBLE:
            status.append(VIEW_NOT_VISIBLE)
        elif chosen[v] == NO_MASK:
            status.append(VIEW_NO_MASKS)
        elif not members[v].any():
            status.append(VIEW_EMPTY)
        elif not view_scores[v] > tau_s:
            status.append(VIEW_BELOW_TAU)
        else:
            status.append(VIEW_OK)
    reason = None if target.any() else _empty_reason(status, view_scores, tau_s)
    return FusionResult(tau_s=tau_s, lift=lift, mask_scores=inputs.scores, chosen=chosen, view_scores=view_scores,
                        view_status=tuple(status), corrected=corrected, members=members, point_score=point_score,
                        source_view=source_view, source_mask=source_mask, target=target,
                        status="ok" if reason is None else "failed", reason=reason, inputs=inputs)


def _empty_reason(status: list[str], view_scores: np.ndarray, tau_s: float) -> str:
    """Why P_target is empty, naming the views a correction marked as not seeing the part."""
    hidden = [v for v, s in enumerate(status) if s == VIEW_NOT_VISIBLE]
    if len(hidden) == len(status):
        return f"every view ({len(status)}) was marked as not seeing the part: no view is left to ground it"
    if all(s in (VIEW_NO_MASKS, VIEW_NOT_VISIBLE) for s in status):
        reason = (f"no view has a mask (all {len(status)} views came back from segmentation empty)" if not hidden
                  else f"no view left has a mask (the other {len(status) - len(hidden)} came back from "
                       "segmentation empty)")
    elif all(s in (VIEW_NO_MASKS, VIEW_EMPTY, VIEW_NOT_VISIBLE) for s in status):
        reason = "the chosen masks contain no points of the cloud"
    else:
        finite = np.where(np.isfinite(view_scores), view_scores, -np.inf)
        best = int(np.argmax(finite))
        reason = (f"every view's best mask scores at or under tau_s = {tau_s:.3f} "
                  f"(highest s_v* = {finite[best]:.3f}, in view {best}): empty P_target")
    if hidden:
        reason += f" (view{'s' if len(hidden) > 1 else ''} {', '.join(map(str, hidden))} marked as not seeing the part)"
    return reason


def _failure_hint(result: FusionResult) -> str:
    if result.reason and "tau_s" in result.reason:
        return "lower tau_s (see the scorer's default_tau_s), or pick the right mask in a view (apply_correction)"
    if result.reason and "no view has a mask" in result.reason:
        return "check that the views show the object, or use SAM's full 'segment everything' mode"
    return "correct a view's mask by hand (apply_correction) or re-run segmentation"


def fuse_views(points: np.ndarray, views: Sequence, masks: Sequence, scores: Sequence, tau_s: float,
               lift: str = DEFAULT_LIFT) -> FusionResult:
    """fuse(FusionInputs(points, views, masks, scores), tau_s, lift)."""
    return fuse(FusionInputs(points=points, views=tuple(views), masks=tuple(masks), scores=tuple(scores)), tau_s, lift)


def apply_correction(base, view: int, *, mask: np.ndarray | None = None, sam_mask_id: int | None = None,
                     positive=None, negative=(), segment: Callable | None = None, score: float | None = None,
                     reason: str = "", tau_s: float | None = None, lift: str | None = None,
                     not_visible: bool = False) -> FusionResult:
    """Replace view ``view``'s chosen mask and fuse again → a new FusionResult.

    ``base``: a FusionResult (its tau_s and lift are kept unless given) or FusionInputs (then
    tau_s is required). Give exactly one of ``mask`` ((H,W) bool), ``sam_mask_id`` (one of the
    view's own masks), ``positive`` clicks ((x, y) pixels, with optional ``negative``), which
    ``segment(view, positive, negative) -> (H,W) bool`` turns into a mask (default: SAM's
    point-prompt call, grounding.sam.segment_with_points), or ``not_visible=True`` (the view
    does not see the part: fusion leaves it out). Further corrections chain on
    ``result.inputs``; the latest correction of a view wins.
    """
    if isinstance(base, FusionResult):
        inputs, tau_s, lift = base.inputs, base.tau_s if tau_s is None else tau_s, lift or base.lift
    elif isinstance(base, FusionInputs):
        inputs, lift = base, lift or DEFAULT_LIFT
        if tau_s is None:
            raise InvalidInputError("apply_correction on FusionInputs needs tau_s", hint="pass tau_s= or a FusionResult")
    else:
        raise InvalidInputError(f"apply_correction takes a FusionResult or FusionInputs, got {type(base).__name__}")
    if not isinstance(view, (int, np.integer)) or not 0 <= view < len(inputs.views):
        raise InvalidInputError(f"view {view!r} out of range: there are {len(inputs.views)} views",
                                hint=f"views are numbered 0..{len(inputs.views) - 1}")
    given = sum(x is not None for x in (mask, sam_mask_id, positive)) + bool(not_visible)
    if given != 1:
        raise InvalidInputError(f"give exactly one of mask, sam_mask_id, positive points or not_visible (got {given})",
                                hint="e.g. apply_correction(result, 2, sam_mask_id=5)")
    v = int(view)
    h, w = inputs.views[v].index.shape
    if not_visible:
        mask = np.zeros((h, w), bool)
        corr = ViewCorrection(view=v, kind=NOT_VISIBLE, mask=mask, score=float("nan"), mask_id=NO_MASK, reason=reason)
        return fuse(replace(inputs, corrections=inputs.corrections + (corr,), cache=inputs.cache), float(tau_s), lift)
    kind, mask_id, pos, neg = "mask", USER_MASK, None, None
    if sam_mask_id is not None:
        n_masks = len(inputs.masks[v])
        if not isinstance(sam_mask_id, (int, np.integer)) or not 0 <= sam_mask_id < n_masks:
            raise InvalidInputError(f"view {v} has {n_masks} SAM masks; there is no mask {sam_mask_id!r}",
                                    hint=f"pick an id in 0..{n_masks - 1}" if n_masks else "this view has no SAM masks: draw one")
        kind, mask_id, mask = "sam_mask", int(sam_mask_id), inputs.masks[v][int(sam_mask_id)]
    elif positive is not None:
        if segment is None:
            from ovgrasp_studio.grounding.sam import segment_with_points as segment
        pos = np.asarray(positive, dtype=np.float32).reshape(-1, 2)
        neg = np.asarray(negative, dtype=np.float32).reshape(-1, 2)
        kind, mask = "points", segment(inputs.views[v], pos, neg)
    mask = np.asarray(mask)
    if mask.shape != (h, w):
        raise InvalidInputError(f"a corrected mask for view {v} must be ({h}, {w}), got {mask.shape}",
                                hint="draw the mask on the view's own image")
    if mask.dtype != bool:
        if not np.isin(np.unique(mask), (0, 1)).all():
            raise InvalidInputError("a corrected mask must be boolean (or 0/1)", hint="threshold it first")
        mask = mask.astype(bool)
    s = CORRECTED_SCORE if score is None else float(score)
    if not np.isfinite(s):
        raise InvalidInputError(f"correction score must be finite, got {score}")
    corr = ViewCorrection(view=v, kind=kind, mask=mask, score=s, mask_id=mask_id, positive=pos, negative=neg,
                          reason=reason)
    new_inputs = replace(inputs, corrections=inputs.corrections + (corr,), cache=inputs.cache)
    return fuse(new_inputs, float(tau_s), lift)


def remove_corrections(base, view: int | None = None) -> FusionResult:
    """Undo the corrections of one view (or all) of a FusionResult and fuse again."""
    if not isinstance(base, FusionResult):
        raise InvalidInputError("remove_corrections takes a FusionResult")
    keep = tuple(c for c in base.inputs.corrections if view is not None and c.view != view)
    return fuse(replace(base.inputs, corrections=keep, cache=base.inputs.cache), base.tau_s, base.lift)


def ground_views(points: np.ndarray, views: Sequence, view_masks: Sequence, target, scorer, tau_s: float | None = None,
                 lift: str = DEFAULT_LIFT) -> FusionResult:
    """Eq. (2)–(4) in one call: score every view's masks against ``target`` with ``scorer``, then fuse.

    ``target``: a TargetPhrase (its prompt ensemble), a phrase, or a (D,) text embedding;
    ``view_masks``: per view (M,H,W) bool or grounding.sam.ViewMasks; tau_s defaults to
    ``scorer.default_tau_s``.
    """
    from ovgrasp_studio.grounding.scorer.base import score_views

    masks = tuple(np.asarray(getattr(m, "masks", m)) for m in view_masks)
    scores = score_views(scorer, target, views, masks)
    tau = scorer.default_tau_s if tau_s is None else float(tau_s)
    return fuse(FusionInputs(points=points, views=tuple(views), masks=masks, scores=tuple(scores)), tau, lift)
