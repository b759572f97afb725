"""Colours the recording uses, in one place so every view agrees on what a colour means."""

from __future__ import annotations

import numpy as np

NO_SCORE = (150, 150, 150)        # points in no view's chosen mask (S(p) = −inf)
TARGET = (255, 40, 200)           # P_target = {p | S(p) > tau_s}
KEPT = (70, 140, 245)             # diffusion candidates the collision filter kept
DROPPED = (170, 90, 210)          # ... and those it dropped
PREDICTED_CLEAN = (250, 200, 60)  # the denoiser's guess x̂₀ at the current denoise_step
DISCARDED = (170, 170, 170)       # final candidates with Score_sem = 0 (Eq. 9 never picks them)
BEST = (255, 255, 255)            # g*: white, thick and labelled, above the ranked colours
CONTACTS = (0, 230, 230)          # C(g*), the cloud points within r_grip of g*'s fingers
CHOSEN_MASK = (255, 30, 30)       # m_v*, the mask whose score a view contributes to S(p)
HAND = (90, 90, 100)
TARGET_PART = (255, 140, 40)      # the asked-for part on the object mesh (ground truth)
OTHER_PART = (150, 170, 200)


def colormap(values: np.ndarray, lo: float | None = None, hi: float | None = None,
             name: str = "viridis") -> np.ndarray:
    """(N,) finite values → (N, 3) uint8 colours, linearly over [lo, hi] (default: their range)."""
    from matplotlib import colormaps

    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return np.zeros((0, 3), np.uint8)
    lo = float(np.min(values)) if lo is None else lo
    hi = float(np.max(values)) if hi is None else hi
    t = np.clip((values - lo) / (hi - lo), 0.0, 1.0) if hi > lo else np.full(values.shape, 0.5)
    return (colormaps[name](t)[:, :3] * 255).round().astype(np.uint8)


def distinct(n: int, alpha: int = 255) -> np.ndarray:
    """n visually distinct RGBA colours (golden-ratio hue steps), stable for a given index."""
    from matplotlib.colors import hsv_to_rgb

    hues = (np.arange(n) * 0.6180339887) % 1.0
    hsv = np.stack([hues, np.full(n, 0.65), np.full(n, 0.95)], axis=1)
    rgb = (hsv_to_rgb(hsv) * 255).round().astype(np.uint8) if n else np.zeros((0, 3), np.uint8)
    return np.concatenate([rgb, np.full((n, 1), alpha, np.uint8)], axis=1)
