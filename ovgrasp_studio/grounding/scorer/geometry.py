"""What a view shows of shape, as image channels: surface normals and depth from its z-buffer.

With label-free colours (perception/materials.py) a mug's handle and body are often one
glaze: colour no longer tells parts apart, shape does. Every view already carries its depth
(grounding/views.View), so the offline scorer gets three more channels per pixel:

- the surface normal's x and y in the camera frame (its z, facing the camera, follows), from
  the cross product of the back-projected depth's image gradients after a valid-aware 5 x 5
  box smoothing (the sensor's depth noise would otherwise dominate the gradients);
- the depth relative to the view's median object depth, in metres, clipped to +-DEPTH_RANGE_M:
  the views are zoomed to fill the frame, so this is the one channel that keeps metric size
  (a 1 cm handle bar and a 7 cm body look alike once zoomed).

Empty pixels are neutral (128), so the grey outside a crop's mask means "no surface".
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

DEPTH_RANGE_M = 0.15      # +- around the median depth: an object's depth extent fits (a 30 cm pan seen edge-on)
SMOOTH = 5                # box side (px) before taking gradients


def _smooth_valid(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Box mean over valid pixels only (so the background's inf never bleeds into the object)."""
    weight = ndimage.uniform_filter(valid.astype(np.float64), SMOOTH, mode="constant")
    total = ndimage.uniform_filter(np.where(valid, values, 0.0), SMOOTH, mode="constant")
    return np.where(weight > 0, total / np.maximum(weight, 1e-12), 0.0)


def camera_normals(depth: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((H,W,3) unit normals in the camera frame facing the camera, (H,W) bool valid)."""
    valid = np.isfinite(depth)
    z = _smooth_valid(np.where(valid, depth, 0.0), valid)
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    points = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=-1)
    du = np.gradient(points, axis=1)
    dv = np.gradient(points, axis=0)
    n = np.cross(du, dv)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n = n / np.maximum(norm, 1e-12)
    n = np.where(n[..., 2:3] > 0, -n, n)                   # the camera looks along +z: normals face -z
    # a normal needs its neighbours: the one-pixel rim of the silhouette has none that are valid
    inner = ndimage.binary_erosion(valid, np.ones((3, 3), bool)) & (norm[..., 0] > 0)
    return np.where(inner[..., None], n, 0.0), inner


def geometry_image(view) -> np.ndarray:
    """(H,W,3) uint8: normal x, normal y, relative depth; 128 where the view shows nothing."""
    depth = np.asarray(view.depth, np.float64)
    normals, inner = camera_normals(depth, np.asarray(view.camera.K, np.float64))
    valid = np.isfinite(depth)
    out = np.full(depth.shape + (3,), 128, np.uint8)
    if not valid.any():
        return out
    rel = np.clip((depth - np.median(depth[valid])) / DEPTH_RANGE_M, -1.0, 1.0)
    out[..., 0] = np.where(inner, np.rint(127.5 + 127.0 * normals[..., 0]), 128).astype(np.uint8)
    out[..., 1] = np.where(inner, np.rint(127.5 + 127.0 * normals[..., 1]), 128).astype(np.uint8)
    out[..., 2] = np.where(valid, np.rint(127.5 + 127.0 * np.where(valid, rel, 0.0)), 128).astype(np.uint8)
    return out
