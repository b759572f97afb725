"""Point and box prompts for the mask editor: a few clicks (or a dragged box) on a view → masks.

``prompt_candidates`` returns every mask SAM offers for the prompt, so the user can choose:
one click alone is ambiguous (a sub-part, the part, the whole object), and SAM answers it
with its three multimask outputs; more clicks, or a box, pin the region down and get SAM's
single-mask output. ``segment_with_points`` keeps SAM's own pick (the highest predicted IoU).
The image embedding is cached by the backend, so each prompt costs one decode.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.sam.backend import MASK_THRESHOLD, SamBackend
from ovgrasp_studio.grounding.sam.transforms import BACKGROUND, FOREGROUND, box_points


def prompt_candidates(view, positive_points=(), negative_points=(), *, box=None,
                      sam: SamBackend | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(M,H,W) bool masks and (M,) predicted IoU for clicks and/or a box (x0, y0, x1, y1) on a
    View (or an RGB array): M = 3 for a single click (SAM's multimask outputs, in SAM's order:
    roughly sub-part, part, whole), else 1."""
    from ovgrasp_studio.grounding.sam.factory import default_sam

    pos = np.asarray(positive_points, dtype=np.float32).reshape(-1, 2)
    neg = np.asarray(negative_points, dtype=np.float32).reshape(-1, 2)
    if len(pos) == 0 and box is None:
        raise InvalidInputError("the mask editor needs at least one positive point or a box",
                                hint="click on the region to keep (or drag a box around it); "
                                     "negative points only carve it")
    sam = sam or default_sam()
    sam.set_image(np.asarray(getattr(view, "rgb", view)))
    pts = [pos, neg]
    labels = [np.full(len(pos), FOREGROUND, np.float32), np.full(len(neg), BACKGROUND, np.float32)]
    if box is not None:
        corners, corner_labels = box_points(box)
        pts.append(corners)
        labels.append(corner_labels)
    pts, labels = np.concatenate(pts)[None], np.concatenate(labels)[None]
    multimask = box is None and len(pts[0]) == 1          # SAM's advice: multimask only when ambiguous
    logits, iou = sam.predict_logits(pts, labels, multimask=multimask)
    return logits[0] > MASK_THRESHOLD, np.asarray(iou[0], np.float32)


def segment_with_points(view, positive_points, negative_points=(), *, sam: SamBackend | None = None) -> np.ndarray:
    """(H,W) bool mask from (x, y) clicks on a View (or an RGB array): positives keep, negatives
    exclude; of SAM's candidates the one with the highest predicted IoU (SAM's advice)."""
    if len(np.asarray(positive_points, dtype=np.float32).reshape(-1, 2)) == 0:
        raise InvalidInputError("the mask editor needs at least one positive point",
                                hint="click on the region to keep; negative points only carve it")
    masks, iou = prompt_candidates(view, positive_points, negative_points, sam=sam)
    return masks[int(np.argmax(iou))]
