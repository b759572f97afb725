"""A view's grounding mask under edit: SAM masks, point and box prompts with a choice among
SAM's candidates, brush strokes, "not visible in this view", undo and redo, and the guard
against masks that swallow the background.

Pure numpy (no widgets), so every edit is testable from the kernel. Pixel coordinates are
(x, y) = (column, row) in the view image, as SAM's prompts take them. Every edit pushes the
state before it on the undo stack (and clears the redo stack); an edit that would change
nothing (a click outside every SAM mask, a stroke wholly off the image) raises
InvalidInputError and leaves everything as it was.

A prompt (the clicks and the box since the last other edit) is segmented as a whole, and its
mask is added to the mask as it was before the prompt's first click. SAM answers a single
click with three candidates (sub-part, part, whole); the highest predicted IoU is taken and
``choose(i)`` takes another.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.notebook.mask_guard import background_warning, object_pixels

# (view, positive (P,2), negative (N,2)[, box=(x0, y0, x1, y1)]) → an (H,W) mask, (M,H,W) masks,
# or ((M,H,W) masks, (M,) predicted IoU); the default is SAM (grounding.sam.prompt_candidates)
Segmenter = Callable[..., object]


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


def as_candidates(result, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """A segmenter's answer as ((M,H,W) bool masks, (M,) scores); scores default to 1."""
    masks, iou = result if isinstance(result, tuple) else (result, None)
    masks = np.asarray(masks, bool)
    masks = masks[None] if masks.ndim == 2 else masks
    if masks.ndim != 3 or masks.shape[1:] != tuple(shape) or not len(masks):
        raise InvalidInputError(f"the segmenter returned masks of shape {masks.shape} for a {tuple(shape)} view")
    iou = np.ones(len(masks), np.float32) if iou is None else np.asarray(iou, np.float32).reshape(-1)
    if len(iou) != len(masks):
        raise InvalidInputError(f"the segmenter returned {len(masks)} masks but {len(iou)} scores")
    return masks, iou


@dataclass(frozen=True, eq=False)
class _State:
    """Everything an undo or redo restores."""
    mask: np.ndarray
    positive: tuple
    negative: tuple
    box: tuple | None
    prompt_base: np.ndarray | None      # the mask before the current prompt's first click
    candidates: np.ndarray | None       # (M,H,W) SAM's answers to the current prompt
    candidate_iou: np.ndarray | None
    choice: int | None
    not_visible: bool


class EditableMask:
    """The working mask of one view, seeded with its current mask (m_v* or a correction);
    ``initial_not_visible``: the correction in force says the view does not see the part."""

    def __init__(self, view, sam_masks: np.ndarray, initial: np.ndarray, segment: Segmenter | None = None,
                 initial_not_visible: bool = False):
        self.view = view
        self.shape = tuple(view.size)
        self.sam_masks = np.asarray(sam_masks, bool).reshape(-1, *self.shape)
        initial = np.asarray(initial, bool)
        if initial.shape != self.shape:
            raise InvalidInputError(f"initial mask has shape {initial.shape}, the view is {self.shape}")
        self.initial = initial.copy()
        self.initial_not_visible = bool(initial_not_visible)
        self._segment = segment
        self._on_object = object_pixels(view)
        self._confirmed: np.ndarray | None = None       # the mask the user kept despite the guard
        self.history: list[tuple[_State, dict]] = []     # (state before, op), oldest first
        self.future: list[tuple[_State, dict]] = []      # (state after, op) that redo replays
        self.ops: list[dict] = []                        # what was done, for the annotation
        self._restore(_State(initial.copy(), (), (), None, None, None, None, None, self.initial_not_visible))

    # --- state ----------------------------------------------------------------------------
    def _state(self) -> _State:
        return _State(self.mask.copy(), tuple(self.positive), tuple(self.negative), self.box,
                      None if self.prompt_base is None else self.prompt_base.copy(), self.candidates,
                      self.candidate_iou, self.choice, self.not_visible)

    def _restore(self, s: _State) -> None:
        self.mask = s.mask.copy()
        self.positive, self.negative = list(s.positive), list(s.negative)
        self.box, self.prompt_base = s.box, None if s.prompt_base is None else s.prompt_base.copy()
        self.candidates, self.candidate_iou, self.choice = s.candidates, s.candidate_iou, s.choice
        self.not_visible = s.not_visible

    def _push(self, op: dict) -> None:
        """Called by an edit once it cannot fail any more, just before it changes the state."""
        self.history.append((self._state(), op))
        self.future.clear()
        self.ops.append(op)
        self.not_visible = False                 # an edit of the mask says the view does show something

    def undo(self) -> bool:
        """Step back one edit; False when there is nothing to undo."""
        if not self.history:
            return False
        before, op = self.history.pop()
        self.future.append((self._state(), op))
        self.ops.pop()
        self._restore(before)
        return True

    def redo(self) -> bool:
        """Replay the last undone edit; False when there is nothing to redo."""
        if not self.future:
            return False
        after, op = self.future.pop()
        self.history.append((self._state(), op))
        self.ops.append(op)
        self._restore(after)
        return True

    def reset(self) -> None:
        self._push({"op": "reset"})
        self.mask = self.initial.copy()
        self._end_prompt()
        self.not_visible = self.initial_not_visible

    def _end_prompt(self) -> None:
        self.positive, self.negative, self.box, self.prompt_base = [], [], None, None
        self.candidates = self.candidate_iou = self.choice = None

    def _pixel(self, x: float, y: float) -> tuple[int, int]:
        h, w = self.shape
        if not (np.isfinite(x) and np.isfinite(y)) or not (0 <= x <= w - 1 and 0 <= y <= h - 1):
            raise InvalidInputError(f"({x:.1f}, {y:.1f}) is off the {w}×{h} image",
                                    hint="click inside the view image")
        return int(round(x)), int(round(y))

    # --- what the state says --------------------------------------------------------------
    @property
    def changed(self) -> bool:
        """An edit exists: the mask, or the "not visible" mark, differs from what is in force."""
        return self.not_visible != self.initial_not_visible or (
            not self.not_visible and not np.array_equal(self.mask, self.initial))

    @property
    def warning(self) -> str | None:
        """The background guard's warning for the working mask (None: plausible, or no edit)."""
        if self.not_visible or not self.changed or not self.mask.any():
            return None
        return background_warning(self.mask, self._on_object)

    @property
    def needs_confirmation(self) -> bool:
        """The guard tripped and the user has not kept this very mask yet."""
        return self.warning is not None and not (self._confirmed is not None
                                                 and np.array_equal(self._confirmed, self.mask))

    def confirm_background(self) -> None:
        """The user keeps the working mask although the guard tripped (applies to this mask only)."""
        self._confirmed = self.mask.copy()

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
        return k, self._toggle(k)

    def toggle_mask(self, k: int) -> bool:
        if not 0 <= k < len(self.sam_masks):
            raise InvalidInputError(f"this view has {len(self.sam_masks)} SAM masks; there is no mask {k}")
        if not self.sam_masks[k].any():
            raise InvalidInputError(f"SAM mask {k} is empty")
        return self._toggle(int(k))

    def _toggle(self, k: int) -> bool:
        m = self.sam_masks[k]
        added = not (self.mask[m].mean() > 0.5)     # mostly inside already → deselect
        self._push({"op": "select" if added else "deselect", "mask": k})
        self.mask = (self.mask | m) if added else (self.mask & ~m)
        self._end_prompt()
        return added

    def mark_not_visible(self) -> None:
        """Say that this view does not see the part: fusion will leave the view out (the mask
        empties; any later edit of the mask takes the mark back)."""
        self._push({"op": "not_visible"})
        self.mask = np.zeros(self.shape, bool)
        self._end_prompt()
        self.not_visible = True

    def add_point(self, x: float, y: float, positive: bool = True) -> np.ndarray:
        """A click of the current prompt; returns the prompt's chosen mask."""
        self._pixel(x, y)
        if not positive and not self.positive and self.box is None:
            raise InvalidInputError("a negative point needs a positive one (or a box) first",
                                    hint="click the region to keep in 'positive' mode, then carve with 'negative'")
        pos = self.positive + ([(float(x), float(y))] if positive else [])
        neg = self.negative + ([] if positive else [(float(x), float(y))])
        op = {"op": "point", "x": float(x), "y": float(y), "positive": bool(positive)}
        return self._prompt(pos, neg, self.box, op)

    def set_box(self, x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
        """A box prompt (two corners, any order; clipped to the image) for the current prompt;
        returns the prompt's chosen mask. A later box replaces this one; clicks refine it."""
        h, w = self.shape
        xs, ys = sorted((float(x0), float(x1))), sorted((float(y0), float(y1)))
        if not np.isfinite(xs + ys).all():
            raise InvalidInputError("a box has non-finite corners")
        if xs[1] < 0 or ys[1] < 0 or xs[0] > w - 1 or ys[0] > h - 1:
            raise InvalidInputError(f"the box lies entirely off the {w}×{h} image", hint="drag the box over the view")
        box = (max(xs[0], 0.0), max(ys[0], 0.0), min(xs[1], w - 1.0), min(ys[1], h - 1.0))
        if box[2] - box[0] < 2 or box[3] - box[1] < 2:
            raise InvalidInputError("the box is too small (under 2 pixels across)", hint="drag a box around the part")
        return self._prompt(self.positive, self.negative, box, {"op": "box", "box": [round(b, 1) for b in box]})

    def _prompt(self, pos: list, neg: list, box, op: dict) -> np.ndarray:
        segment = self._segment
        if segment is None:
            from ovgrasp_studio.grounding.sam import prompt_candidates as segment
        p, n = np.asarray(pos, np.float32).reshape(-1, 2), np.asarray(neg, np.float32).reshape(-1, 2)
        answer = segment(self.view, p, n) if box is None else segment(self.view, p, n, box=box)
        masks, iou = as_candidates(answer, self.shape)
        base = self.mask if self.prompt_base is None else self.prompt_base
        base = base.copy()
        choice = int(np.argmax(iou))
        self._push(op)
        self.prompt_base, self.positive, self.negative, self.box = base, list(pos), list(neg), box
        self.candidates, self.candidate_iou, self.choice = masks, iou, choice
        self.mask = base | masks[choice]
        return masks[choice]

    def choose(self, i: int) -> np.ndarray:
        """Take SAM's candidate i for the current prompt instead (SAM's order; see candidate_iou)."""
        if self.candidates is None:
            raise InvalidInputError("no prompt to choose a candidate for",
                                    hint="click in 'positive' mode (or drag a box) first")
        if not 0 <= i < len(self.candidates):
            raise InvalidInputError(f"the prompt has {len(self.candidates)} candidate(s); there is no candidate {i}")
        self._push({"op": "choose", "candidate": int(i)})
        self.choice = int(i)
        self.mask = self.prompt_base | self.candidates[int(i)]
        return self.candidates[int(i)]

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
