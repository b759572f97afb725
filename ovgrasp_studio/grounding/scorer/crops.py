"""Masked crops of a view: what a scorer's image tower sees of one mask.

A crop is the square around the mask's bounding box, widened by ``margin`` × its longer side
on every side (at least ``min_side`` view pixels), resampled to ``size`` × ``size`` by area
averaging (k × k bilinear sub-samples per output pixel), so thin masks keep their aspect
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
    import torch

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
    boxes = square_boxes(mask_boxes(masks), spec.margin, spec.min_side,
                         image.shape[:2] if spec.within_image else None)
    with torch.inference_mode():
        img = torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1).float()[None]
        grid, k = _sampling_grid(boxes, s, image.shape[:2])
        inside = (grid.abs() <= 1).all(dim=-1).float()[:, None]                   # sub-sample lies on the image
        rgb = _area_sample(img, grid.reshape(1, m * s * k, s * k, 2), k).reshape(3, m, s, s).transpose(0, 1)
        cov = _area_sample(inside, None, k)                                        # fraction of each pixel on the image
        soft = _area_sample(torch.from_numpy(masks).float()[:, None], grid, k, inside)[:, 0].clamp_(0, 1)
        fill = torch.tensor(spec.fill, dtype=torch.float32)[None, :, None, None]
        rgb = cov * rgb + (1 - cov) * fill                 # off-image samples read as the fill grey
        if spec.background != "keep":
            outside = fill if spec.background == "grey" else spec.dim * rgb + (1 - spec.dim) * fill
            w = soft[:, None]
            rgb = w * rgb + (1 - w) * outside
        out = rgb.round().clamp_(0, 255).to(torch.uint8).permute(0, 2, 3, 1).numpy()
    return out, soft.numpy()


MAX_SUPERSAMPLE = 4


def _sampling_grid(boxes: np.ndarray, size: int, image_hw: tuple[int, int]):
    """(M, S·k, S·k, 2) grid_sample coordinates of k × k sub-samples per output pixel, and k.

    k = the largest box side over the output size (at most MAX_SUPERSAMPLE), so averaging the
    sub-samples is an area average when shrinking; k = 1 when enlarging.
    """
    import torch

    h, w = image_hw
    k = int(np.clip(np.ceil((boxes[:, 2] - boxes[:, 0]).max() / size), 1, MAX_SUPERSAMPLE))
    n = size * k
    t = (np.arange(n) + 0.5) / n                                        # sub-sample centres in [0, 1]
    xs = boxes[:, 0:1] + t[None] * (boxes[:, 2:3] - boxes[:, 0:1])      # pixel-edge coordinates
    ys = boxes[:, 1:2] + t[None] * (boxes[:, 3:4] - boxes[:, 1:2])
    gx = torch.from_numpy((2 * xs / w - 1).astype(np.float32))          # align_corners=False convention
    gy = torch.from_numpy((2 * ys / h - 1).astype(np.float32))
    grid = torch.stack([gx[:, None, :].expand(-1, n, -1), gy[:, :, None].expand(-1, -1, n)], dim=-1)
    return grid, k


def _area_sample(x, grid, k: int, weight=None):
    """Bilinear samples at ``grid`` (edge pixels repeat outside), times ``weight``, averaged over k × k blocks.

    ``grid`` None: ``x`` already holds the samples (only the block average is taken).
    """
    import torch.nn.functional as F

    out = x if grid is None else F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
    if weight is not None:
        out = out * weight
    return F.avg_pool2d(out, k) if k > 1 else out
