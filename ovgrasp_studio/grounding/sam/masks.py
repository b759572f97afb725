"""Mask proposals of one view, and the filters SAM's automatic generator applies to them.

The filters reuse segment_anything.utils.amg (stability score, mask → box) and torchvision's
NMS, as SamAutomaticMaskGenerator does: predicted IoU > pred_iou_thresh, stability score ≥
stability_thresh, then box NMS at box_nms_thresh keeping the higher predicted IoU.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.grounding.sam.backend import MASK_THRESHOLD


@dataclass(frozen=True, eq=False)
class ViewMasks:
    masks: np.ndarray            # (M,H,W) bool
    predicted_iou: np.ndarray    # (M,) float32, the decoder's own quality estimate
    stability: np.ndarray        # (M,) float32, IoU of the mask thresholded at ±offset
    prompts: np.ndarray          # (M,2) float32 (x, y) view pixel of the positive point that made it
    segment: np.ndarray          # (M,) int32 cloud segment that seeded the prompt; -1 for grid prompts

    def __len__(self) -> int:
        return len(self.masks)

    @classmethod
    def empty(cls, h: int, w: int) -> "ViewMasks":
        return cls(np.zeros((0, h, w), bool), np.zeros(0, np.float32), np.zeros(0, np.float32),
                   np.zeros((0, 2), np.float32), np.zeros(0, np.int32))

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"masks": self.masks, "predicted_iou": self.predicted_iou, "stability": self.stability,
                "prompts": self.prompts, "segment": self.segment}

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray]) -> "ViewMasks":
        return cls(a["masks"].astype(bool), a["predicted_iou"], a["stability"], a["prompts"], a["segment"])

    @staticmethod
    def concatenate(parts: list["ViewMasks"]) -> "ViewMasks":
        return ViewMasks(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                           ("masks", "predicted_iou", "stability", "prompts", "segment")))


def filter_logits(logits: np.ndarray, iou: np.ndarray, prompts: np.ndarray, segment: np.ndarray | None = None, *,
                  pred_iou_thresh: float = 0.88, stability_thresh: float = 0.95, stability_offset: float = 1.0,
                  on_cloud: np.ndarray | None = None, min_on_cloud: float = 0.5, min_area: int = 1) -> ViewMasks:
    """Threshold a batch of logits (B,H,W) into masks and keep the good ones (before NMS).

    on_cloud (H,W) bool: pixels where a point was drawn; a mask mostly off the cloud (the
    view's background) is dropped, since nothing of P lies there to lift back to 3D.
    """
    import torch
    from segment_anything.utils.amg import calculate_stability_score

    seg = np.full(len(iou), -1, np.int32) if segment is None else np.asarray(segment, np.int32)
    keep = iou > pred_iou_thresh
    t = torch.from_numpy(np.ascontiguousarray(logits[keep]))
    stab = calculate_stability_score(t, MASK_THRESHOLD, stability_offset).numpy().astype(np.float32)
    masks = (t > MASK_THRESHOLD).numpy()
    good = stab >= stability_thresh
    area = masks.sum(axis=(1, 2))
    good &= area >= min_area
    if on_cloud is not None:
        inside = (masks & on_cloud[None]).sum(axis=(1, 2))
        good &= inside >= min_on_cloud * np.maximum(area, 1)
    idx = np.flatnonzero(keep)[good]
    return ViewMasks(masks[good], iou[idx].astype(np.float32), stab[good], np.asarray(prompts, np.float32)[idx],
                     seg[idx])


def nms(proposals: ViewMasks, box_nms_thresh: float = 0.7) -> ViewMasks:
    """Drop masks whose box overlaps a better one's by IoU > box_nms_thresh; sorted by predicted IoU."""
    import torch
    from segment_anything.utils.amg import batched_mask_to_box
    from torchvision.ops.boxes import batched_nms

    if len(proposals) == 0:
        return proposals
    masks = torch.from_numpy(proposals.masks)
    boxes = batched_mask_to_box(masks).float()
    scores = torch.from_numpy(proposals.predicted_iou.astype(np.float32))
    keep = batched_nms(boxes, scores, torch.zeros(len(scores)), iou_threshold=box_nms_thresh).numpy()
    return ViewMasks(*(getattr(proposals, f)[keep] for f in
                       ("masks", "predicted_iou", "stability", "prompts", "segment")))
