"""SE(3) in numpy: rigid transforms as 4×4 homogeneous matrices, batched over leading dims.

``T = [[R, t], [0, 1]]`` maps a point p (column vector) to R p + t; ``compose(a, b) = a @ b``
applies b first. Leading dims broadcast, so K poses act on N points as
``apply(T[:, None], points[None])`` → ``[K, N, 3]``.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.lie._checks import as_float_array, check_trailing


def from_rt(r, t) -> np.ndarray:
    """``[..., 3, 3]`` rotations and ``[..., 3]`` translations (broadcast) → ``[..., 4, 4]``."""
    r = as_float_array(r, "R")
    t = as_float_array(t, "t")
    check_trailing(r.shape, (3, 3), "R")
    check_trailing(t.shape, (3,), "t")
    batch = np.broadcast_shapes(r.shape[:-2], t.shape[:-1])
    out = np.zeros(batch + (4, 4), dtype=np.result_type(r, t))
    out[..., :3, :3] = r
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def to_rt(tf) -> tuple[np.ndarray, np.ndarray]:
    """``[..., 4, 4]`` → (``[..., 3, 3]`` rotation, ``[..., 3]`` translation), as copies."""
    tf = as_float_array(tf, "T")
    check_trailing(tf.shape, (4, 4), "T")
    return tf[..., :3, :3].copy(), tf[..., :3, 3].copy()


def compose(a, b) -> np.ndarray:
    """a ∘ b (b applied first), broadcast over leading dims."""
    a = as_float_array(a, "a")
    b = as_float_array(b, "b")
    check_trailing(a.shape, (4, 4), "a")
    check_trailing(b.shape, (4, 4), "b")
    return a @ b


def inverse(tf) -> np.ndarray:
    """Exact rigid inverse [[Rᵀ, −Rᵀ t], [0, 1]] (no general matrix inversion)."""
    r, t = to_rt(tf)
    rt = np.swapaxes(r, -1, -2)
    return from_rt(rt, -np.einsum("...ij,...j->...i", rt, t))


def apply(tf, points) -> np.ndarray:
    """R p + t for ``points [..., 3]``; leading dims of T and points broadcast."""
    tf = as_float_array(tf, "T")
    points = as_float_array(points, "points")
    check_trailing(tf.shape, (4, 4), "T")
    check_trailing(points.shape, (3,), "points")
    return np.einsum("...ij,...j->...i", tf[..., :3, :3], points) + tf[..., :3, 3]
