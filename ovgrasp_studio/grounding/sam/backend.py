"""The interface every SAM backend offers, and the prompt → mask logic they share.

A backend encodes an image (``set_image``) and decodes point prompts into SAM's four mask
tokens at low resolution (``predict_low_res``): token 0 is the single-mask output meant for
unambiguous prompts, tokens 1–3 the multimask outputs (roughly sub-part, part, whole) that
SAM's automatic generator uses. Everything else is built on those two methods here.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.sam.transforms import FULL_WINDOW, check_prompts, image_region, sample_logits

MASK_THRESHOLD = 0.0       # SAM's logit threshold


@runtime_checkable
class SamBackend(Protocol):
    name: str

    def set_image(self, rgb: np.ndarray) -> None:
        """Encode an (H,W,3) uint8 image once; later predictions reuse the embedding."""

    @property
    def image_hw(self) -> tuple[int, int]: ...

    def predict_low_res(self, points: np.ndarray, labels: np.ndarray,
                        window=FULL_WINDOW) -> tuple[np.ndarray, np.ndarray]:
        """Points (B,P,2) (x, y) image pixels, labels (B,P) → logits (B,4,4h,4w), IoU (B,4), decoded on
        the window (x0, y0, x1, y1) of the 64² embedding tokens (default all: 256² logits); the logits
        cover transforms.window_frame(window). Points keep their image coordinates."""

    def predict_logits(self, points: np.ndarray, labels: np.ndarray,
                       multimask: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(B,M,H,W) logits and (B,M) predicted IoU at image size; M = 3 with multimask else 1."""

    def predict(self, points: np.ndarray, labels: np.ndarray,
                multimask: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """One prompt of P points → masks (M,H,W) bool and predicted IoU (M,)."""


def select_tokens(low_res: np.ndarray, iou: np.ndarray, multimask: bool) -> tuple[np.ndarray, np.ndarray]:
    """SAM's choice: token 0 for one mask, tokens 1–3 for multimask output."""
    sl = slice(1, 4) if multimask else slice(0, 1)
    return low_res[:, sl], iou[:, sl]


class SamBackendBase:
    """predict_logits / predict on top of a subclass's set_image, image_hw and predict_low_res."""

    name = "sam"

    def predict_logits(self, points: np.ndarray, labels: np.ndarray,
                       multimask: bool = False) -> tuple[np.ndarray, np.ndarray]:
        low, iou = select_tokens(*self.predict_low_res(points, labels), multimask)
        return sample_logits(low, image_region(self.image_hw), self.image_hw), iou

    def predict(self, points: np.ndarray, labels: np.ndarray,
                multimask: bool = False) -> tuple[np.ndarray, np.ndarray]:
        pts, lab = check_prompts(points, labels, self.image_hw)
        if len(pts) != 1:
            raise InvalidInputError(f"predict takes one prompt of P points, got {len(pts)} prompts",
                                    hint="use predict_logits for a batch of prompts")
        logits, iou = self.predict_logits(pts, lab, multimask)
        return logits[0] > MASK_THRESHOLD, iou[0]
