"""Several views in one encoder image: one SAM encoder pass serves them all.

Views are resized into the cells of a grid on a 1024 × 1024 canvas (SAM's encoder frame, so
the canvas is encoded without a further resize). Coordinates map between a view and its
tile through the pixel-edge convention: canvas_x + 0.5 = x0 + (view_x + 0.5) × sx.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.sam.transforms import ENCODER_SIZE


@dataclass(frozen=True)
class TileLayout:
    n_tiles: int
    view_hw: tuple[int, int]
    tile_hw: tuple[int, int]                  # each view's size on the canvas
    origins: tuple[tuple[int, int], ...]      # (x0, y0) of each tile on the canvas
    canvas: int = ENCODER_SIZE

    @classmethod
    def grid(cls, n_tiles: int, view_hw: tuple[int, int], canvas: int = ENCODER_SIZE) -> "TileLayout":
        """As large tiles as fit: ceil(sqrt(n)) columns, rows as needed (6 views of 256²: 3 × 2 of 341²)."""
        if n_tiles < 1:
            raise InvalidInputError("a tile layout needs at least one view", hint="pass a non-empty list of views")
        h, w = view_hw
        cols = int(np.ceil(np.sqrt(n_tiles)))
        rows = int(np.ceil(n_tiles / cols))
        scale = min(canvas / (cols * w), canvas / (rows * h))
        th, tw = int(np.floor(h * scale)), int(np.floor(w * scale))
        origins = tuple(((k % cols) * tw, (k // cols) * th) for k in range(n_tiles))
        return cls(n_tiles, (h, w), (th, tw), origins, canvas)

    @property
    def scale_xy(self) -> np.ndarray:
        return np.array([self.tile_hw[1] / self.view_hw[1], self.tile_hw[0] / self.view_hw[0]], dtype=np.float64)

    def view_to_canvas(self, k: int, xy: np.ndarray) -> np.ndarray:
        return ((np.asarray(xy, np.float64) + 0.5) * self.scale_xy + self.origins[k] - 0.5).astype(np.float32)

    def canvas_to_view(self, k: int, xy: np.ndarray) -> np.ndarray:
        return ((np.asarray(xy, np.float64) + 0.5 - self.origins[k]) / self.scale_xy - 0.5).astype(np.float32)

    def region(self, k: int) -> tuple[float, float, float, float]:
        """Tile k as (x0, y0, x1, y1) pixel edges of the canvas."""
        x0, y0 = self.origins[k]
        return (float(x0), float(y0), float(x0 + self.tile_hw[1]), float(y0 + self.tile_hw[0]))

    def compose(self, images: list[np.ndarray], background=(255, 255, 255)) -> np.ndarray:
        """The (canvas, canvas, 3) uint8 image holding every view in its tile."""
        if len(images) != self.n_tiles:
            raise InvalidInputError(f"layout has {self.n_tiles} tiles, got {len(images)} images",
                                    hint="build the layout for this many views")
        out = np.empty((self.canvas, self.canvas, 3), dtype=np.uint8)
        out[:] = np.asarray(background, dtype=np.uint8)
        th, tw = self.tile_hw
        for (x0, y0), img in zip(self.origins, images):
            if img.shape[:2] != self.view_hw:
                raise InvalidInputError(f"all views must be {self.view_hw}, got {img.shape[:2]}",
                                        hint="render every view at one image_size")
            cell = img if (th, tw) == img.shape[:2] else np.asarray(Image.fromarray(img).resize((tw, th), Image.BILINEAR))
            out[y0:y0 + th, x0:x0 + tw] = cell
        return out
