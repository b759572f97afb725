"""SAM's input and output conventions: longest side → 1024, mean/std, zero padding bottom/right;
decoder logits (256 × 256 for the whole 1024 frame) resampled back to image pixels.

Point prompts are (x, y) pixel coordinates of the original image (x = column); they are
scaled by the same per-axis factors as the image. A box prompt rides along as two more points
with SAM's corner labels (2: top left, 3: bottom right), as SAM's ONNX export takes it.
"""

from __future__ import annotations

import numpy as np
from PIL import Image

from ovgrasp_studio.errors import InvalidInputError

ENCODER_SIZE = 1024
PIXEL_MEAN = np.array([123.675, 116.28, 103.53], dtype=np.float32)
PIXEL_STD = np.array([58.395, 57.12, 57.375], dtype=np.float32)
BACKGROUND, FOREGROUND, BOX_TOP_LEFT, BOX_BOTTOM_RIGHT = 0.0, 1.0, 2.0, 3.0     # SAM's point labels


def check_rgb(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 2 or rgb.shape[1] < 2:
        raise InvalidInputError(f"SAM needs an (H,W,3) RGB image, got shape {rgb.shape}",
                                hint="pass a uint8 RGB array, e.g. View.rgb")
    if rgb.dtype != np.uint8:
        raise InvalidInputError(f"SAM needs a uint8 image, got {rgb.dtype}", hint="convert with np.uint8 (0..255)")
    return rgb


def resized_shape(h: int, w: int, target: int = ENCODER_SIZE) -> tuple[int, int]:
    scale = target / max(h, w)
    return int(round(h * scale)), int(round(w * scale))


def encoder_input(rgb: np.ndarray, target: int = ENCODER_SIZE) -> np.ndarray:
    """(1,3,target,target) float32: resized, normalised, zero-padded."""
    rgb = check_rgb(rgb)
    h, w = rgb.shape[:2]
    nh, nw = resized_shape(h, w, target)
    img = rgb if (nh, nw) == (h, w) else np.asarray(Image.fromarray(rgb).resize((nw, nh), Image.BILINEAR))
    x = np.zeros((1, 3, target, target), dtype=np.float32)
    x[0, :, :nh, :nw] = ((img.astype(np.float32) - PIXEL_MEAN) / PIXEL_STD).transpose(2, 0, 1)
    return x


def scale_points(points: np.ndarray, image_hw: tuple[int, int], target: int = ENCODER_SIZE) -> np.ndarray:
    """Original-image (x, y) → encoder-frame (x, y)."""
    h, w = image_hw
    nh, nw = resized_shape(h, w, target)
    return np.asarray(points, dtype=np.float32) * np.array([nw / w, nh / h], dtype=np.float32)


def check_prompts(points, labels, image_hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Validate (B,P,2) points and (B,P) labels (1 = foreground, 0 = background); (P,2) means B = 1."""
    pts = np.asarray(points, dtype=np.float32)
    lab = np.asarray(labels, dtype=np.float32)
    if pts.ndim == 2:
        pts, lab = pts[None], lab[None] if lab.ndim == 1 else lab
    if pts.ndim != 3 or pts.shape[2] != 2 or pts.shape[1] == 0 or lab.shape != pts.shape[:2]:
        raise InvalidInputError(f"point prompts must be (P,2) or (B,P,2) with matching labels, got points "
                                f"{np.shape(points)} and labels {np.shape(labels)}",
                                hint="one (x, y) pixel per prompt point and one label (1 keep, 0 exclude) each")
    if not np.isfinite(pts).all():
        raise InvalidInputError("point prompts contain NaN/inf", hint="pass pixel coordinates")
    h, w = image_hw
    if (pts[..., 0] < -0.5).any() or (pts[..., 0] > w - 0.5).any() or (pts[..., 1] < -0.5).any() or (pts[..., 1] > h - 0.5).any():
        raise InvalidInputError(f"a point prompt lies outside the {w}x{h} image",
                                hint="points are (x, y) = (column, row) pixel coordinates")
    if not np.isin(lab, (BACKGROUND, FOREGROUND, BOX_TOP_LEFT, BOX_BOTTOM_RIGHT)).all():
        raise InvalidInputError("point labels must be 1 (foreground), 0 (background) or 2, 3 (a box's corners)",
                                hint="e.g. labels=[1, 1, 0]")
    corners = np.stack([(lab == BOX_TOP_LEFT).sum(axis=1), (lab == BOX_BOTTOM_RIGHT).sum(axis=1)], axis=1)
    if not ((corners == 0) | (corners == 1)).all() or not (corners[:, 0] == corners[:, 1]).all():
        raise InvalidInputError("box corner labels 2 and 3 must come as one pair per prompt",
                                hint="a box is [x0, y0] with label 2 and [x1, y1] with label 3")
    return pts, lab


def box_points(box) -> tuple[np.ndarray, np.ndarray]:
    """A box (x0, y0, x1, y1) in image pixels → its two corner points and their labels (2, 3)."""
    b = np.asarray(box, dtype=np.float32).reshape(-1)
    if b.shape != (4,) or not np.isfinite(b).all():
        raise InvalidInputError(f"a box prompt is (x0, y0, x1, y1), got {np.shape(box)}",
                                hint="e.g. box=(10, 20, 60, 80)")
    lo, hi = np.minimum(b[:2], b[2:]), np.maximum(b[:2], b[2:])
    return np.stack([lo, hi]), np.array([BOX_TOP_LEFT, BOX_BOTTOM_RIGHT], np.float32)


EMBED_SIDE = 64        # the image embedding is 64 × 64 tokens, one per 16 × 16 encoder pixels
TOKEN_PX = ENCODER_SIZE // EMBED_SIDE
FULL_WINDOW = (0, 0, EMBED_SIDE, EMBED_SIDE)


def token_window(box: tuple[float, float, float, float], margin: int = 0) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) of the embedding tokens covering an encoder-frame box (pixel edges)
    and ``margin`` tokens around it (clipped to the grid)."""
    x0, y0, x1, y1 = (np.asarray(box, np.float64) + np.array([-1, -1, 1, 1]) * margin * TOKEN_PX)
    tx0, ty0 = (int(np.clip(np.floor(v / TOKEN_PX), 0, EMBED_SIDE - 1)) for v in (x0, y0))
    tx1, ty1 = (int(np.clip(np.ceil(v / TOKEN_PX), 1, EMBED_SIDE)) for v in (x1, y1))
    return (tx0, ty0, max(tx1, tx0 + 1), max(ty1, ty0 + 1))


def check_window(window) -> tuple[int, int, int, int]:
    x0, y0, x1, y1 = (int(v) for v in window)
    if not (0 <= x0 < x1 <= EMBED_SIDE and 0 <= y0 < y1 <= EMBED_SIDE):
        raise InvalidInputError(f"a decoder window must lie in the {EMBED_SIDE}² token grid, got {tuple(window)}",
                                hint="build it with transforms.token_window(box)")
    return x0, y0, x1, y1


def window_frame(window) -> tuple[float, float, float, float]:
    """The encoder-frame box (pixel edges) that a window's low-res logits cover."""
    return tuple(float(v * TOKEN_PX) for v in check_window(window))


def sample_logits(low_res: np.ndarray, region: tuple[float, float, float, float], out_hw: tuple[int, int],
                  frame: tuple[float, float, float, float] = (0.0, 0.0, ENCODER_SIZE, ENCODER_SIZE)) -> np.ndarray:
    """Resample decoder logits (..., h, w) that cover ``frame`` (x0, y0, x1, y1 of the encoder frame,
    pixel edges, 1024 units; default the whole frame at 256²) over ``region`` onto an (H, W) grid
    of pixel centres: (..., H, W) float32.

    One bilinear sample per output pixel; SAM's own postprocess (upsample to 1024, crop, resize)
    is the same map done in two steps. A region lets one embedding of a tiled image serve
    each tile; a frame, logits decoded on a window of the embedding (window_frame).
    """
    import torch
    import torch.nn.functional as F

    lead, (lh, lw) = low_res.shape[:-2], low_res.shape[-2:]
    x = torch.from_numpy(np.ascontiguousarray(low_res, dtype=np.float32)).reshape(1, -1, lh, lw)
    h, w = out_hw
    x0, y0, x1, y1 = region
    fx0, fy0, fx1, fy1 = frame
    xs = x0 + (np.arange(w) + 0.5) * (x1 - x0) / w          # encoder-frame coordinates of pixel centres
    ys = y0 + (np.arange(h) + 0.5) * (y1 - y0) / h
    gx = torch.from_numpy((2 * (xs - fx0) / (fx1 - fx0) - 1).astype(np.float32))   # align_corners=False
    gy = torch.from_numpy((2 * (ys - fy0) / (fy1 - fy0) - 1).astype(np.float32))
    grid = torch.stack(torch.meshgrid(gy, gx, indexing="ij")[::-1], dim=-1)[None]
    out = F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
    return out.reshape(*lead, h, w).numpy()


def image_region(image_hw: tuple[int, int]) -> tuple[float, float, float, float]:
    """The part of the encoder frame an (H, W) image occupies after resizing."""
    nh, nw = resized_shape(*image_hw)
    return (0.0, 0.0, float(nw), float(nh))
