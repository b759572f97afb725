"""Geometric part proposals that join SAM's mask pool: parts no image shows an edge of.

A bowl's or a mug's rim is the top band of one smooth, one-coloured wall: nothing in a
rendered view separates it from the body. On held-out bowls a SAM click in the middle of the
rim gives masks of IoU <= 0.51 against it in every view (mugs: up to 0.76), and the fast
mode's pool held no rim mask the scorer would choose (part IoU 0.00 for bowl rims, 0.09 for
mug rims in the grounding benchmark). The cloud knows the band, so it is proposed as a
mask in every view that shows it, and the vision-language scorer decides, as for any SAM
mask, whether it is what the instruction asks for. ``up`` is the world's +z (the views'
convention too: grounding.views).
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.mask_sources import GEOMETRY_SEGMENT
from ovgrasp_studio.grounding.sam.masks import ViewMasks

# The suite's rims are 8-12 mm bands (objects.procedural bowl and mug), household rims and
# lips about the same; part of the measured gain comes from that match.
TOP_BAND_M = 0.01


def top_band(points: np.ndarray, thickness_m: float = TOP_BAND_M) -> np.ndarray:
    """(N,) bool: the points within ``thickness_m`` of the cloud's highest point."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise InvalidInputError(f"points must be a non-empty (N, 3) array, got {p.shape}")
    if not thickness_m > 0:
        raise InvalidInputError(f"the band thickness must be positive, got {thickness_m}", hint="e.g. 0.01 (1 cm)")
    return p[:, 2] >= p[:, 2].max() - float(thickness_m)


def proposal_masks(views: list, selected: np.ndarray, min_pixels: int = 50) -> list[ViewMasks]:
    """One mask per view of the drawn pixels whose point is ``selected`` ((N,) bool over the
    rendered cloud); a view showing fewer than ``min_pixels`` of them gets none. The mask's
    predicted IoU and stability are 1 (it is exact by construction), its prompt the pixel
    nearest the mask's centroid and its segment GEOMETRY_SEGMENT."""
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
                             np.array([[xs[k], ys[k]]], np.float32), np.full(1, GEOMETRY_SEGMENT, np.int32)))
    return out


def with_geometry_proposals(per_view: list[ViewMasks], views: list, points: np.ndarray,
                            top_band_m: float = TOP_BAND_M) -> list[ViewMasks]:
    """SAM's masks per view followed by the geometric proposals (none when ``top_band_m`` is 0).
    Appended after SAM's box NMS on purpose: a band's box is nearly the whole object's box,
    so NMS would drop the one or the other."""
    if not top_band_m:
        return list(per_view)
    if len(per_view) != len(views):
        raise InvalidInputError(f"{len(per_view)} mask sets for {len(views)} views")
    proposals = proposal_masks(views, top_band(points, top_band_m))
    return [ViewMasks.concatenate([sam, geo]) for sam, geo in zip(per_view, proposals)]
