"""Geometric part proposals that join SAM's mask pool: parts no image shows an edge of.

A bowl's or a mug's rim is the top band of one smooth, one-coloured wall: nothing in a
rendered view separates it from the body. On held-out bowls a SAM click in the middle of the
rim gives masks of IoU <= 0.51 against it in every view (mugs: up to 0.76), and the fast
mode's pool held no rim mask the scorer would choose (part IoU 0.00 for bowl rims, 0.09 for
mug rims in the grounding benchmark). The cloud knows the band, so it is proposed as a
mask in every view that shows it, and the vision-language scorer decides, as for any SAM
mask, whether it is what the instruction asks for. ``up`` is the world's +z (the views'
convention too: grounding.views).

The second proposal is a tall object's **waist**, its narrowest horizontal section (a
bottle's neck, a vase's or a glass's stem). A neck is a few square centimetres of the same
wall: SAM's masks on the tiled canvas cover a held-out bottle's neck with IoU <= 0.39 in every
view, while the scorer gives the true neck mask 0.77-0.87 (tau_s 0.55), so 30 % of bench
bottle trials ended without a grasp. The cloud's width profile finds it.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.mask_sources import GEOMETRY_SEGMENT, WAIST_SEGMENT
from ovgrasp_studio.grounding.sam.masks import ViewMasks

# The suite's rims are 8-12 mm bands (objects.procedural bowl and mug), household rims and
# lips about the same; part of the measured gain comes from that match.
TOP_BAND_M = 0.01

# The waist: the cloud is cut into horizontal slabs of WAIST_SLAB_M; a slab's width is its
# points' horizontal extent along their main direction. Only an upright object at least
# WAIST_MIN_ASPECT times as tall as wide has one, and only where its narrowest slab is at most
# WAIST_MAX_RATIO of its widest; the waist is the run of slabs around the narrowest within
# WAIST_TOLERANCE of its width (a bottle's cap is ~10 % wider than its neck, slab-to-slab
# noise ~4 %). Neither mugs, bowls nor boxes of the suite qualify (height <= 1.5 x width).
WAIST_SLAB_M = 0.004
WAIST_MIN_ASPECT = 2.0
WAIST_MAX_RATIO = 0.6
WAIST_TOLERANCE = 0.07
WAIST_MIN_SLAB_POINTS = 10


def top_band(points: np.ndarray, thickness_m: float = TOP_BAND_M) -> np.ndarray:
    """(N,) bool: the points within ``thickness_m`` of the cloud's highest point."""
    p = _check_points(points)
    if not thickness_m > 0:
        raise InvalidInputError(f"the band thickness must be positive, got {thickness_m}", hint="e.g. 0.01 (1 cm)")
    return p[:, 2] >= p[:, 2].max() - float(thickness_m)


def _check_points(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise InvalidInputError(f"points must be a non-empty (N, 3) array, got {p.shape}")
    return p


def horizontal_width(xy: np.ndarray) -> float:
    """Extent of 2-D points along their principal direction (a partial ring's chord ~ its diameter)."""
    centred = xy - xy.mean(axis=0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0]
    return float(np.ptp(centred @ axis))


def waist(points: np.ndarray, slab_m: float = WAIST_SLAB_M) -> np.ndarray:
    """(N,) bool: the points of the cloud's waist (see the constants above); all False when
    the object is not tall enough or has no pronounced narrowing."""
    p = _check_points(points)
    none = np.zeros(len(p), bool)
    z = p[:, 2]
    height = float(np.ptp(z))
    if height < WAIST_MIN_ASPECT * horizontal_width(p[:, :2]) or height < 3 * slab_m:
        return none
    slab = np.minimum(((z - z.min()) / slab_m).astype(np.int64), int(height / slab_m))
    counts = np.bincount(slab)
    widths = np.full(len(counts), np.nan)
    for k in np.flatnonzero(counts >= WAIST_MIN_SLAB_POINTS):
        widths[k] = horizontal_width(p[slab == k, :2])
    if np.isnan(widths).all():
        return none
    narrowest = int(np.nanargmin(widths))
    if widths[narrowest] > WAIST_MAX_RATIO * np.nanmax(widths):
        return none
    limit = widths[narrowest] * (1 + WAIST_TOLERANCE)
    lo = hi = narrowest           # grow over slabs as narrow as the limit (a sparse slab ends the run)
    while lo > 0 and widths[lo - 1] <= limit:
        lo -= 1
    while hi < len(widths) - 1 and widths[hi + 1] <= limit:
        hi += 1
    return (slab >= lo) & (slab <= hi)


def proposal_masks(views: list, selected: np.ndarray, min_pixels: int = 50,
                   segment: int = GEOMETRY_SEGMENT) -> list[ViewMasks]:
    """One mask per view of the drawn pixels whose point is ``selected`` ((N,) bool over the
    rendered cloud); a view showing fewer than ``min_pixels`` of them gets none. The mask's
    predicted IoU and stability are 1 (it is exact by construction), its prompt the pixel
    nearest the mask's centroid and its segment id ``segment`` (grounding.mask_sources)."""
    selected = np.asarray(selected, bool)
    out = []
    for view in views:
        h, w = view.size
        mask = (view.index >= 0) & selected[np.maximum(view.index, 0)]
        if mask.sum() < min_pixels:
            out.append(ViewMasks.empty(h, w))
            continue
        ys, xs = np.nonzero(mask)
        k = int(np.argmin((xs - xs.mean()) ** 2 + (ys - ys.mean()) ** 2))
        out.append(ViewMasks(mask[None], np.ones(1, np.float32), np.ones(1, np.float32),
                             np.array([[xs[k], ys[k]]], np.float32), np.full(1, segment, np.int32)))
    return out


def with_geometry_proposals(per_view: list[ViewMasks], views: list, points: np.ndarray,
                            top_band_m: float = TOP_BAND_M, with_waist: bool = True) -> list[ViewMasks]:
    """SAM's masks per view followed by the geometric proposals: the top band (none when
    ``top_band_m`` is 0), then the waist (when ``with_waist`` and the cloud has one).
    Appended after SAM's box NMS on purpose: a band's box is nearly the whole object's box,
    so NMS would drop the one or the other."""
    if len(per_view) != len(views):
        raise InvalidInputError(f"{len(per_view)} mask sets for {len(views)} views")
    proposals = ([(top_band(points, top_band_m), GEOMETRY_SEGMENT)] if top_band_m else []) \
        + ([(waist(points), WAIST_SEGMENT)] if with_waist else [])
    out = list(per_view)
    for selected, segment in proposals:
        if selected.any():
            out = [ViewMasks.concatenate([a, b]) for a, b in zip(out, proposal_masks(views, selected, segment=segment))]
    return out
