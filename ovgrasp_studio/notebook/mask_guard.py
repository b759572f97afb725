"""A guard against masks that swallow the background.

One positive click once came back as 96 % of the image, table and backdrop included, and was
previewed like any other mask. A part of an object cannot cover most of what is *not* the
object, so a mask is held back (a visible warning; apply needs the user's confirmation) when
it covers more than MAX_IMAGE_SHARE of the image, or more than MAX_BACKGROUND_SHARE of the
pixels where the view shows no point of the object's cloud (View.index < 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_IMAGE_SHARE = 0.6          # a view frames its object: a part is never most of the picture
MAX_BACKGROUND_SHARE = 0.5     # "most of the non-object pixels"


@dataclass(frozen=True)
class Coverage:
    image_share: float                 # mask pixels / image pixels
    background_share: float | None     # mask pixels off the object / non-object pixels (None: no such pixels known)

    @property
    def swallows_background(self) -> bool:
        return self.image_share > MAX_IMAGE_SHARE or (
            self.background_share is not None and self.background_share > MAX_BACKGROUND_SHARE)

    def warning(self) -> str | None:
        if not self.swallows_background:
            return None
        parts = [f"{self.image_share:.0%} of the image"]
        if self.background_share is not None:
            parts.append(f"{self.background_share:.0%} of the pixels that are not the object")
        return (f"this mask covers {' and '.join(parts)} (the guard: over {MAX_IMAGE_SHARE:.0%} of the image or "
                f"{MAX_BACKGROUND_SHARE:.0%} of the background): it looks like the background, not a part")


def object_pixels(view) -> np.ndarray | None:
    """(H, W) bool: pixels showing a point of the cloud (View.index ≥ 0), or None if unknown."""
    index = getattr(view, "index", None)
    return None if index is None else np.asarray(index) >= 0


def coverage(mask: np.ndarray, on_object: np.ndarray | None) -> Coverage:
    mask = np.asarray(mask, bool)
    background = None
    if on_object is not None and (~on_object).any():
        background = float(np.count_nonzero(mask & ~on_object) / np.count_nonzero(~on_object))
    return Coverage(image_share=float(mask.mean()) if mask.size else 0.0, background_share=background)


def background_warning(mask: np.ndarray, on_object: np.ndarray | None) -> str | None:
    """The guard's warning for ``mask`` (None: the mask is plausible)."""
    return coverage(mask, on_object).warning()
