"""Several views in one encoder image: one SAM encoder pass serves them all.

Each view, or a crop of it around the drawn cloud, is resized into a cell of a grid on a
1024 × 1024 canvas (SAM's encoder frame, so the canvas is encoded without a further resize).
Cropping matters for long objects: six views of a bottle, each a tall thin strip, pack as six
columns at a larger scale than six squares would. Coordinates map between a view and its tile
through the pixel-edge convention: canvas_x + 0.5 = x0 + (view_x + 0.5 - crop_x0) × sx.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.sam.transforms import ENCODER_SIZE


@dataclass(frozen=True)
class TileLayout:
    view_hw: tuple[int, int]
    crops: tuple[tuple[int, int, int, int], ...]    # (x0, y0, x1, y1) of each view shown, view pixels
    tiles: tuple[tuple[int, int, int, int], ...]    # (x0, y0, x1, y1) where it lands on the canvas
    canvas: int = ENCODER_SIZE

    @property
    def n_tiles(self) -> int:
        return len(self.tiles)

    @classmethod
    def grid(cls, n_tiles: int, view_hw: tuple[int, int], crops=None, canvas: int = ENCODER_SIZE) -> "TileLayout":
        """The largest common scale at which the crops (default: whole views) fit a grid of equal cells.

        Six whole views of 256²: 3 × 2 tiles of 341². Cells are as large as the largest crop.
        """
        if n_tiles < 1:
            raise InvalidInputError("a tile layout needs at least one view", hint="pass a non-empty list of views")
        h, w = view_hw
        crops = tuple((0, 0, w, h) for _ in range(n_tiles)) if crops is None else tuple(tuple(int(v) for v in c) for c in crops)
        if len(crops) != n_tiles or any(not (0 <= c[0] < c[2] <= w and 0 <= c[1] < c[3] <= h) for c in crops):
            raise InvalidInputError(f"need {n_tiles} crops inside the {w}x{h} views, got {crops}",
                                    hint="crops are (x0, y0, x1, y1) pixel edges")
        cw = max(c[2] - c[0] for c in crops)
        ch = max(c[3] - c[1] for c in crops)
        best = max(((min(canvas / (cols * cw), canvas / (int(np.ceil(n_tiles / cols)) * ch)), cols)
                    for cols in range(1, n_tiles + 1)), key=lambda t: (round(t[0], 9), t[1]))
        scale, cols = best
        cell_w, cell_h = int(np.floor(cw * scale)), int(np.floor(ch * scale))
        tiles = []
        for k, (x0, y0, x1, y1) in enumerate(crops):
            ox, oy = (k % cols) * cell_w, (k // cols) * cell_h
            tiles.append((ox, oy, ox + max(1, int(np.floor((x1 - x0) * scale))), oy + max(1, int(np.floor((y1 - y0) * scale)))))
        return cls((h, w), crops, tuple(tiles), canvas)

    def scale_xy(self, k: int) -> np.ndarray:
        cx0, cy0, cx1, cy1 = self.crops[k]
        tx0, ty0, tx1, ty1 = self.tiles[k]
        return np.array([(tx1 - tx0) / (cx1 - cx0), (ty1 - ty0) / (cy1 - cy0)], dtype=np.float64)

    def view_to_canvas(self, k: int, xy: np.ndarray) -> np.ndarray:
        c, t = self.crops[k], self.tiles[k]
        return ((np.asarray(xy, np.float64) + 0.5 - c[:2]) * self.scale_xy(k) + t[:2] - 0.5).astype(np.float32)

    def canvas_to_view(self, k: int, xy: np.ndarray) -> np.ndarray:
        c, t = self.crops[k], self.tiles[k]
        return ((np.asarray(xy, np.float64) + 0.5 - t[:2]) / self.scale_xy(k) + c[:2] - 0.5).astype(np.float32)

    def region(self, k: int) -> tuple[float, float, float, float]:
        """The whole view k in canvas pixel edges (reaching past its tile where it was cropped)."""
        h, w = self.view_hw
        x0, y0 = self.view_to_canvas(k, np.array([-0.5, -0.5])) + 0.5
        x1, y1 = self.view_to_canvas(k, np.array([w - 0.5, h - 0.5])) + 0.5
        return (float(x0), float(y0), float(x1), float(y1))

    def shown(self, k: int) -> np.ndarray:
        """(H, W) bool: the view pixels inside crop k (the rest of the view was not encoded)."""
        x0, y0, x1, y1 = self.crops[k]
        out = np.zeros(self.view_hw, dtype=bool)
        out[y0:y1, x0:x1] = True
        return out

    def compose(self, images: list[np.ndarray], background=(255, 255, 255)) -> np.ndarray:
        """The (canvas, canvas, 3) uint8 image holding every (cropped) view in its tile."""
        if len(images) != self.n_tiles:
            raise InvalidInputError(f"layout has {self.n_tiles} tiles, got {len(images)} images",
                                    hint="build the layout for this many views")
        out = np.empty((self.canvas, self.canvas, 3), dtype=np.uint8)
        out[:] = np.asarray(background, dtype=np.uint8)
        for (cx0, cy0, cx1, cy1), (tx0, ty0, tx1, ty1), img in zip(self.crops, self.tiles, images):
            if img.shape[:2] != self.view_hw:
                raise InvalidInputError(f"all views must be {self.view_hw}, got {img.shape[:2]}",
                                        hint="render every view at one image_size")
            crop = np.ascontiguousarray(img[cy0:cy1, cx0:cx1])
            size = (tx1 - tx0, ty1 - ty0)
            out[ty0:ty1, tx0:tx1] = crop if crop.shape[1::-1] == size else np.asarray(
                Image.fromarray(crop).resize(size, Image.BILINEAR))
        return out


def cloud_crop(index: np.ndarray, margin: int = 8) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) around a view's drawn pixels plus ``margin`` of context; the whole view if empty."""
    h, w = index.shape
    rows, cols = np.flatnonzero((index >= 0).any(axis=1)), np.flatnonzero((index >= 0).any(axis=0))
    if len(rows) == 0:
        return (0, 0, w, h)
    return (max(0, cols[0] - margin), max(0, rows[0] - margin), min(w, cols[-1] + 1 + margin), min(h, rows[-1] + 1 + margin))
