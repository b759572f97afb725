"""Point prompts for the mask editor: a few clicks on a view → one mask."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.sam.backend import MASK_THRESHOLD, SamBackend


def segment_with_points(view, positive_points, negative_points=(), *, sam: SamBackend | None = None) -> np.ndarray:
    """(H,W) bool mask from (x, y) clicks on a View (or an RGB array): positives keep, negatives exclude.

    One positive click alone is ambiguous, so SAM's three multimask outputs are decoded and
    the one with the highest predicted IoU wins (SAM's advice); with more clicks the
    single-mask output is used. The image embedding is cached, so each click costs one decode.
    """
    from ovgrasp_studio.grounding.sam.factory import default_sam

    sam = sam or default_sam()
    rgb = getattr(view, "rgb", view)
    pos = np.asarray(positive_points, dtype=np.float32).reshape(-1, 2)
    neg = np.asarray(negative_points, dtype=np.float32).reshape(-1, 2)
    if len(pos) == 0:
        raise InvalidInputError("the mask editor needs at least one positive point",
                                hint="click on the region to keep; negative points only carve it")
    sam.set_image(np.asarray(rgb))
    pts = np.concatenate([pos, neg])[None]
    labels = np.concatenate([np.ones(len(pos)), np.zeros(len(neg))])[None].astype(np.float32)
    multimask = len(pts[0]) == 1
    logits, iou = sam.predict_logits(pts, labels, multimask=multimask)
    best = int(np.argmax(iou[0]))
    return logits[0, best] > MASK_THRESHOLD
