"""A view's grounding mask under edit: pick SAM masks, point prompts, brush strokes, undo.

Pure numpy (no widgets), so every edit is testable from the kernel. Pixel coordinates are
(x, y) = (column, row) in the view image, as SAM's point prompts take them. Every edit
pushes the previous mask on the undo stack; an edit that would change nothing (a click
outside every SAM mask, a stroke wholly off the image) raises InvalidInputError and leaves
the mask as it was.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

Segmenter = Callable[[object, np.ndarray, np.ndarray], np.ndarray]   # (view, positive, negative) → (H,W) bool


def stroke_mask(shape: tuple[int, int], points, radius: float) -> tuple[np.ndarray, int]:
    """Pixels within ``radius`` of the polyline through ``points``; returns (mask, points off the image)."""
    h, w = shape
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    if len(pts) == 0:
        raise InvalidInputError("a brush stroke needs at least one point")
    if not np.isfinite(pts).all():
        raise InvalidInputError("a brush stroke has non-finite coordinates")
    if not (np.isfinite(radius) and radius > 0):
        raise InvalidInputError(f"brush radius must be positive, got {radius}")
    off = int(np.count_nonzero((pts[:, 0] < 0) | (pts[:, 0] > w - 1) | (pts[:, 1] < 0) | (pts[:, 1] > h - 1)))
    # Densify so fast drags leave no gaps, then stamp a disk at every sample.
    dense = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / max(radius / 2, 0.5))))
        dense.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    dense = np.concatenate(dense)
    yy, xx = np.mgrid[0:h, 0:w]
    mask = np.zeros(shape, bool)
    r2 = radius * radius
    for x, y in dense:
        x0, x1 = int(max(0, np.floor(x - radius))), int(min(w, np.ceil(x + radius) + 1))
        y0, y1 = int(max(0, np.floor(y - radius))), int(min(h, np.ceil(y + radius) + 1))
        if x0 >= x1 or y0 >= y1:
            continue
        mask[y0:y1, x0:x1] |= (xx[y0:y1, x0:x1] - x) ** 2 + (yy[y0:y1, x0:x1] - y) ** 2 <= r2
    return mask, off


class EditableMask:
    """The working mask of one view, seeded with its current mask (m_v* or a correction)."""

    def __init__(self, view, sam_masks: np.ndarray, initial: np.ndarray, segment: Segmenter | None = None):
        self.view = view
        self.shape = tuple(view.size)
        self.sam_masks = np.asarray(sam_masks, bool).reshape(-1, *self.shape)
        initial = np.asarray(initial, bool)
        if initial.shape != self.shape:
            raise InvalidInputError(f"initial mask has shape {initial.shape}, the view is {self.shape}")
        self.initial = initial.copy()
        self.mask = initial.copy()
        self.history: list[tuple[np.ndarray, list, list, np.ndarray | None]] = []
        self.positive: list[tuple[float, float]] = []
        self.negative: list[tuple[float, float]] = []
        self._prompt_base: np.ndarray | None = None     # the mask before the current point prompts
        self._segment = segment
        self.ops: list[dict] = []                        # what was done, for the annotation

    # --- bookkeeping ----------------------------------------------------------------------
    def _push(self, op: dict) -> None:
        self.history.append((self.mask.copy(), list(self.positive), list(self.negative),
                             None if self._prompt_base is None else self._prompt_base.copy()))
        self.ops.append(op)

    def undo(self) -> bool:
        """Step back one edit; False when there is nothing to undo."""
        if not self.history:
            return False
        self.mask, self.positive, self.negative, self._prompt_base = self.history.pop()
        self.ops.pop()
        return True

    def reset(self) -> None:
        self._push({"op": "reset"})
        self.mask = self.initial.copy()
        self._end_prompt()

    def _end_prompt(self) -> None:
        self.positive, self.negative, self._prompt_base = [], [], None

    def _pixel(self, x: float, y: float) -> tuple[int, int]:
        h, w = self.shape
        if not (np.isfinite(x) and np.isfinite(y)) or not (0 <= x <= w - 1 and 0 <= y <= h - 1):
            raise InvalidInputError(f"({x:.1f}, {y:.1f}) is off the {w}×{h} image",
                                    hint="click inside the view image")
        return int(round(x)), int(round(y))

    # --- edits --------------------------------------------------------------------------
    def mask_at(self, x: float, y: float) -> int | None:
        """The smallest SAM mask holding pixel (x, y), or None."""
        col, row = self._pixel(x, y)
        hits = np.flatnonzero(self.sam_masks[:, row, col]) if len(self.sam_masks) else np.zeros(0, int)
        if not len(hits):
            return None
        return int(hits[np.argmin(self.sam_masks[hits].sum(axis=(1, 2)))])

    def toggle_at(self, x: float, y: float) -> tuple[int, bool]:
        """Select (add) or deselect (remove) the SAM mask under the click; returns (mask, added)."""
        k = self.mask_at(x, y)
        if k is None:
            raise InvalidInputError(f"no SAM mask covers pixel ({x:.0f}, {y:.0f})",
                                    hint="click on a tinted region, or paint the region with the brush")
        m = self.sam_masks[k]
        added = not (self.mask[m].mean() > 0.5)     # mostly inside already → deselect
        self._push({"op": "select" if added else "deselect", "mask": k})
        self.mask = (self.mask | m) if added else (self.mask & ~m)
        self._end_prompt()
        return k, added

    def toggle_mask(self, k: int) -> bool:
        if not 0 <= k < len(self.sam_masks):
            raise InvalidInputError(f"this view has {len(self.sam_masks)} SAM masks; there is no mask {k}")
        ys, xs = np.nonzero(self.sam_masks[k])
        if not len(xs):
            raise InvalidInputError(f"SAM mask {k} is empty")
        m = self.sam_masks[k]
        added = not (self.mask[m].mean() > 0.5)
        self._push({"op": "select" if added else "deselect", "mask": int(k)})
        self.mask = (self.mask | m) if added else (self.mask & ~m)
        self._end_prompt()
        return added

    def add_point(self, x: float, y: float, positive: bool = True) -> np.ndarray:
        """A point prompt: SAM segments from every point of the current prompt, and its mask is
        added to the mask as it was before the first point."""
        col, row = self._pixel(x, y)
        if not positive and not self.positive:
            raise InvalidInputError("a negative point needs a positive one first",
                                    hint="click the region to keep in 'positive' mode, then carve with 'negative'")
        segment = self._segment
        if segment is None:
            from ovgrasp_studio.grounding.sam import segment_with_points as segment
        pos = self.positive + ([(float(x), float(y))] if positive else [])
        neg = self.negative + ([] if positive else [(float(x), float(y))])
        prompt = np.asarray(segment(self.view, np.asarray(pos, np.float32), np.asarray(neg, np.float32).reshape(-1, 2)),
                            bool)
        if prompt.shape != self.shape:
            raise InvalidInputError(f"the segmenter returned a {prompt.shape} mask for a {self.shape} view")
        base = self.mask if self._prompt_base is None else self._prompt_base
        self._push({"op": "point", "x": float(x), "y": float(y), "positive": bool(positive)})
        self._prompt_base = base.copy()
        self.positive, self.negative = pos, neg
        self.mask = base | prompt
        return prompt

    def stroke(self, points, radius: float, erase: bool = False) -> int:
        """Paint (or erase) along a stroke; returns how many of its points lay off the image
        (they are ignored). A stroke wholly off the image changes nothing and raises."""
        m, off = stroke_mask(self.shape, points, radius)
        if not m.any():
            raise InvalidInputError(f"the brush stroke lies entirely off the {self.shape[1]}×{self.shape[0]} image",
                                    hint="paint over the view image")
        self._push({"op": "erase" if erase else "paint", "points": np.asarray(points, float).round(1).tolist(),
                    "radius": float(radius)})
        self.mask = (self.mask & ~m) if erase else (self.mask | m)
        self._end_prompt()
        return off

    @property
    def changed(self) -> bool:
        return not np.array_equal(self.mask, self.initial)
