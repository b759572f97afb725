"""Prompts from the geometry: the cloud cut into surface patches, one prompt per visible patch.

The fast mode asks SAM only where the cloud says something is: k-means over position and
unoriented normal splits the cloud into ~12 patches (a mug's handle apart from its body,
a bottle's neck apart from its shoulder), and each patch seen in a view gets one point
prompt at its most interior visible pixel (the pixel farthest from any patch border, which,
unlike a projected medoid, lies on the patch even for a ring-shaped or half-hidden patch).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt

from ovgrasp_studio.grounding.normals import estimate_normals


def segment_cloud(points: np.ndarray, normals: np.ndarray | None = None, n_segments: int = 12,
                  normal_weight: float = 0.5, iterations: int = 20) -> np.ndarray:
    """(N,) int32 patch label of each point; deterministic (farthest-point initialisation)."""
    p = np.asarray(points, dtype=np.float64)
    n = estimate_normals(p) if normals is None else np.asarray(normals, dtype=np.float64)
    k = int(min(n_segments, len(p)))
    centre = p.mean(axis=0)
    radius = max(np.sqrt(((p - centre) ** 2).sum(axis=1).max()), 1e-9)
    # n nᵀ (upper triangle, off-diagonals × √2) does not change when a normal flips sign
    r2 = np.sqrt(2.0)
    nn = np.stack([n[:, 0] ** 2, n[:, 1] ** 2, n[:, 2] ** 2, r2 * n[:, 0] * n[:, 1], r2 * n[:, 0] * n[:, 2],
                   r2 * n[:, 1] * n[:, 2]], axis=1)
    feats = np.hstack([(p - centre) / radius, normal_weight * nn])
    first = int(np.argmin(((p - centre) ** 2).sum(axis=1)))
    chosen = [first]
    d = ((feats - feats[first]) ** 2).sum(axis=1)
    for _ in range(k - 1):
        nxt = int(np.argmax(d))
        chosen.append(nxt)
        d = np.minimum(d, ((feats - feats[nxt]) ** 2).sum(axis=1))
    centres = feats[chosen].copy()
    labels = np.zeros(len(p), dtype=np.int64)
    for _ in range(iterations):
        dist = ((feats[:, None, :] - centres[None]) ** 2).sum(axis=2)
        new = dist.argmin(axis=1)
        if np.array_equal(new, labels) and _ > 0:
            break
        labels = new
        counts = np.bincount(labels, minlength=k)
        sums = np.zeros_like(centres)
        np.add.at(sums, labels, feats)
        alive = counts > 0
        centres[alive] = sums[alive] / counts[alive, None]
    return labels.astype(np.int32)


def view_prompts(index: np.ndarray, labels: np.ndarray, min_pixels: int = 30,
                 allowed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """For one view's index map: ((S,2) float32 (x, y) prompt pixels, (S,) int32 patch ids).

    A patch with fewer than ``min_pixels`` visible pixels gets no prompt, nor one whose
    ``allowed[patch]`` is False.
    """
    seg = np.where(index >= 0, labels[np.maximum(index, 0)], -1)
    # a pixel is on a border if a 4-neighbour belongs to another patch or to the background
    padded = np.pad(seg, 1, constant_values=-1)
    border = np.zeros(seg.shape, dtype=bool)
    for dy, dx in ((0, 1), (1, 0), (2, 1), (1, 2)):
        border |= padded[dy:dy + seg.shape[0], dx:dx + seg.shape[1]] != seg
    depth_in = distance_transform_edt(~border)            # distance to the nearest border
    flat_seg, flat_d = seg.ravel(), depth_in.ravel()
    drawn = np.flatnonzero(flat_seg >= 0)
    counts = np.bincount(flat_seg[drawn], minlength=int(labels.max()) + 1)
    order = drawn[np.lexsort((-flat_d[drawn], flat_seg[drawn]))]     # by patch, most interior first
    first = order[np.r_[True, flat_seg[order][1:] != flat_seg[order][:-1]]]
    keep = counts[flat_seg[first]] >= min_pixels
    if allowed is not None:
        keep &= np.asarray(allowed, bool)[flat_seg[first]]
    first = first[keep]
    w = seg.shape[1]
    xy = np.stack([first % w, first // w], axis=1).astype(np.float32)
    return xy, flat_seg[first].astype(np.int32)


def best_views(indices: list[np.ndarray], labels: np.ndarray, per_segment: int) -> np.ndarray:
    """(V, S) bool: for each patch, the ``per_segment`` views that show most of its pixels."""
    n_seg = int(labels.max()) + 1
    counts = np.stack([np.bincount(labels[ix[ix >= 0]], minlength=n_seg) for ix in indices])   # (V, S)
    order = np.argsort(-counts, axis=0, kind="stable")[:per_segment]
    chosen = np.zeros_like(counts, dtype=bool)
    np.put_along_axis(chosen, order, True, axis=0)
    return chosen & (counts > 0)
