"""COCO run-length encoding of binary masks, compatible with pycocotools' maskApi.

Counts run over the mask in column-major (Fortran) order and start with a run of zeros; the
compressed string form is pycocotools' (rleToString / rleFrString: 5-bit groups, delta-coded
from the count two back, offset by 48). Both forms are valid COCO ``segmentation`` values.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError


def _check(mask) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise InvalidInputError(f"a mask must be 2-D (H, W), got shape {mask.shape}")
    return mask.astype(bool)


def run_lengths(mask) -> list[int]:
    flat = _check(mask).ravel(order="F")
    if flat.size == 0:
        return [0]
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    bounds = np.concatenate([[0], change, [flat.size]])
    counts = np.diff(bounds).tolist()
    return ([0] + counts) if flat[0] else counts


def counts_to_string(counts: list[int]) -> str:
    out = []
    for i, x in enumerate(counts):
        x = int(x) - (int(counts[i - 2]) if i > 2 else 0)
        more = True
        while more:
            c = x & 0x1F
            x >>= 5
            more = (x != -1) if (c & 0x10) else (x != 0)
            if more:
                c |= 0x20
            out.append(chr(c + 48))
    return "".join(out)


def string_to_counts(s: str) -> list[int]:
    counts: list[int] = []
    p = 0
    while p < len(s):
        x, k, more = 0, 0, True
        while more:
            c = ord(s[p]) - 48
            x |= (c & 0x1F) << (5 * k)
            more = bool(c & 0x20)
            p += 1
            k += 1
            if not more and (c & 0x10):
                x |= -1 << (5 * k)
        if len(counts) > 2:
            x += counts[-2]
        counts.append(x)
    return counts


def encode(mask, compressed: bool = True) -> dict:
    """{"size": [H, W], "counts": str (compressed) or list of ints}."""
    mask = _check(mask)
    counts = run_lengths(mask)
    return {"size": [int(mask.shape[0]), int(mask.shape[1])],
            "counts": counts_to_string(counts) if compressed else counts}


def decode(rle: dict) -> np.ndarray:
    h, w = (int(x) for x in rle["size"])
    counts = string_to_counts(rle["counts"]) if isinstance(rle["counts"], str) else [int(c) for c in rle["counts"]]
    if sum(counts) != h * w:
        raise InvalidInputError(f"RLE counts sum to {sum(counts)}, expected {h * w} for a {h}×{w} mask")
    values = np.zeros(len(counts), bool)
    values[1::2] = True
    return np.repeat(values, counts).reshape((h, w), order="F")


def area(mask) -> int:
    return int(_check(mask).sum())


def bbox(mask) -> list[int]:
    """COCO [x, y, width, height] of the mask's pixels (zeros for an empty mask)."""
    ys, xs = np.nonzero(_check(mask))
    if not len(xs):
        return [0, 0, 0, 0]
    return [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)]
