"""Masked crops of a view: what a scorer's image tower sees of one mask.

A crop is the square around the mask's bounding box, widened by ``margin`` × its longer side
on every side (at least ``min_side`` view pixels), snapped to the pixel grid and resampled to
``size`` × ``size`` (PIL: box filter = area average when shrinking, bilinear when enlarging), so thin masks keep their aspect
ratio and tiny masks are not blown up into noise. Outside the mask the pixels are

- ``"grey"``: replaced by a flat grey (the CLIP default, as in mask-crop open-vocabulary
  segmentation: CLIP then sees the region's shape and colour only, not its neighbours);
- ``"dim"``:  blended towards grey by ``1 - dim`` (keeps a faint context);
- ``"keep"``: left as they are (a context crop; the mask is then given as a separate channel).

Grey rather than blur: the views are splatted renders on a flat background, where a blur
keeps most of the neighbouring part's colour and shape, which is what the crop must not show.
Parts of the square outside the image are filled with the same grey. The soft mask resampled
into the crop is returned too (the offline tower takes it as a fourth channel).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

BACKGROUNDS = ("grey", "dim", "keep")


@dataclass(frozen=True)
class CropSpec:
    size: int = 48                      # output side, px
    margin: float = 0.15                # added on every side, as a fraction of the box's longer side
    min_side: float = 12.0              # view px: the smallest square a crop covers
    background: str = "grey"            # grey | dim | keep (see module docstring)
    fill: tuple[int, int, int] = (128, 128, 128)
    dim: float = 0.4                    # "dim": weight of the original pixel outside the mask
    within_image: bool = False          # cap the square at the image and shift it inside (context crops)

    def __post_init__(self):
        if self.background not in BACKGROUNDS:
            raise InvalidInputError(f"unknown crop background {self.background!r}",
                                    hint=f"use one of {', '.join(BACKGROUNDS)}")
        if self.size < 4 or self.margin < 0 or self.min_side < 1 or not 0 <= self.dim <= 1:
            raise InvalidInputError(f"bad crop spec {self}", hint="size >= 4 px, margin >= 0, min_side >= 1, dim in [0,1]")


def mask_boxes(masks: np.ndarray) -> np.ndarray:
    """(M,4) float64 pixel-edge boxes (x0, y0, x1, y1) of (M,H,W) bool masks; a pixel (i, j) spans [j, j+1)."""
    masks = np.asarray(masks, dtype=bool)
    rows, cols = masks.any(axis=2), masks.any(axis=1)
    if not (rows.any(axis=1).all()):
        raise InvalidInputError("an empty mask has no bounding box", hint="drop empty masks first")
    y0 = rows.argmax(axis=1)
    y1 = masks.shape[1] - rows[:, ::-1].argmax(axis=1)
    x0 = cols.argmax(axis=1)
    x1 = masks.shape[2] - cols[:, ::-1].argmax(axis=1)
    return np.stack([x0, y0, x1, y1], axis=1).astype(np.float64)


def square_boxes(boxes: np.ndarray, margin: float, min_side: float,
                 within_hw: tuple[int, int] | None = None) -> np.ndarray:
    """Squares centred on ``boxes`` with side max(w, h) × (1 + 2 margin), at least ``min_side``.

    ``within_hw``: cap the side at the image's longer side and shift the square into the image
    where it fits (a context crop then never shows more than the view itself).
    """
    boxes = np.asarray(boxes, dtype=np.float64)
    centre = 0.5 * (boxes[:, :2] + boxes[:, 2:])
    side = np.maximum((boxes[:, 2:] - boxes[:, :2]).max(axis=1) * (1 + 2 * margin), min_side)
    if within_hw is not None:
        h, w = within_hw
        side = np.minimum(side, max(h, w))
        for axis, extent in ((0, w), (1, h)):
            half = 0.5 * side
            lo = np.minimum(half, 0.5 * extent)                 # centred on the image when wider than it
            hi = np.maximum(extent - half, 0.5 * extent)
            centre[:, axis] = np.clip(centre[:, axis], lo, hi)
    half = 0.5 * side[:, None]
    return np.hstack([centre - half, centre + half])


def masked_crops(image: np.ndarray, masks: np.ndarray, spec: CropSpec = CropSpec()) -> tuple[np.ndarray, np.ndarray]:
    """Crops of every mask: ((M,S,S,3) uint8 RGB, (M,S,S) float32 soft mask in [0,1]).

    ``image`` (H,W,3) uint8 and ``masks`` (M,H,W) bool (see module docstring for the rules).
    """
    image = np.asarray(image)
    masks = np.asarray(masks, dtype=bool)
    if masks.ndim == 2:
        masks = masks[None]
    if image.ndim != 3 or image.shape[2] != 3 or masks.ndim != 3 or masks.shape[1:] != image.shape[:2]:
        raise InvalidInputError(f"need an (H,W,3) image and (M,H,W) masks of its size, got {image.shape} and {masks.shape}",
                                hint="pass View.rgb and that view's masks")
    m, s = len(masks), spec.size
    if m == 0:
        return np.zeros((0, s, s, 3), np.uint8), np.zeros((0, s, s), np.float32)
    boxes = pixel_squares(square_boxes(mask_boxes(masks), spec.margin, spec.min_side,
                                       image.shape[:2] if spec.within_image else None))
    fill = np.asarray(spec.fill, dtype=np.uint8)
    rgb = np.empty((m, s, s, 3), np.uint8)
    soft = np.empty((m, s, s), np.float32)
    for i, box in enumerate(boxes):
        rgb[i], soft[i] = _crop_one(image, masks[i], box, s, fill)
    if spec.background != "keep":
        w = soft[..., None]
        pix = rgb.astype(np.float32)
        outside = fill.astype(np.float32) if spec.background == "grey" else spec.dim * pix + (1 - spec.dim) * fill
        rgb = np.clip(np.rint(w * pix + (1 - w) * outside), 0, 255).astype(np.uint8)
    return rgb, soft


def pixel_squares(boxes: np.ndarray) -> np.ndarray:
    """(M,4) int64 squares on the pixel grid (x0, y0, x0 + side, y0 + side), side >= 1."""
    side = np.maximum(np.rint(boxes[:, 2] - boxes[:, 0]), 1).astype(np.int64)
    x0 = np.rint(0.5 * (boxes[:, 0] + boxes[:, 2]) - 0.5 * side).astype(np.int64)
    y0 = np.rint(0.5 * (boxes[:, 1] + boxes[:, 3]) - 0.5 * side).astype(np.int64)
    return np.stack([x0, y0, x0 + side, y0 + side], axis=1)


def _crop_one(image: np.ndarray, mask: np.ndarray, box, size: int, fill: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One square: copy the part inside the image onto a fill-coloured canvas, then resize.

    Shrinking uses PIL's box filter (an exact area average), enlarging bilinear interpolation.
    """
    from PIL import Image

    x0, y0, x1, y1 = (int(v) for v in box)
    side = x1 - x0
    h, w = mask.shape
    ix0, iy0, ix1, iy1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    canvas = np.empty((side, side, 3), np.uint8)
    canvas[:] = fill
    mcanvas = np.zeros((side, side), np.uint8)
    if ix1 > ix0 and iy1 > iy0:
        canvas[iy0 - y0:iy1 - y0, ix0 - x0:ix1 - x0] = image[iy0:iy1, ix0:ix1]
        mcanvas[iy0 - y0:iy1 - y0, ix0 - x0:ix1 - x0] = mask[iy0:iy1, ix0:ix1] * np.uint8(255)
    if side == size:
        return canvas, mcanvas.astype(np.float32) / 255.0
    resample = Image.BOX if side > size else Image.BILINEAR
    rgb = np.asarray(Image.fromarray(canvas).resize((size, size), resample))
    soft = np.asarray(Image.fromarray(mcanvas).resize((size, size), resample), dtype=np.float32) / 255.0
    return rgb, soft
