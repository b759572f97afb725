"""Checking and resizing the point cloud the generator and Q_geo are given."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

# Below this many points PointNet++'s first level has nothing to sample; the paper's
# robustness study goes down to 128, so 32 is "far too small", not merely sparse.
MIN_POINTS = 32
# A cloud whose points all lie within 2 mm of their centroid is one blob, not an object.
MIN_EXTENT_M = 0.002


def validate_cloud(cloud, *, min_points: int = MIN_POINTS) -> np.ndarray:
    """(N, 3) float32 world cloud, or InvalidInputError saying what is wrong with it."""
    try:
        arr = np.asarray(cloud, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"the point cloud is not a numeric array: {exc}",
                                "pass an (N, 3) array of xyz coordinates in metres") from exc
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidInputError(f"the point cloud has shape {arr.shape}, expected (N, 3)",
                                "pass xyz coordinates only, one row per point")
    if arr.shape[0] == 0:
        raise InvalidInputError("the point cloud is empty",
                                "check the observation: the object may be out of view or the depth crop too tight")
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).any(1).sum())
        raise InvalidInputError(f"the point cloud has {bad} points with NaN or inf coordinates",
                                "drop invalid depth pixels before back-projection (cloud[np.isfinite(cloud).all(1)])")
    if arr.shape[0] < min_points:
        raise InvalidInputError(f"the point cloud has only {arr.shape[0]} points; at least {min_points} are needed",
                                "move the camera closer or use a larger crop so the object covers more pixels")
    spread = np.linalg.norm(arr - arr.mean(0), axis=1).max()
    if spread < MIN_EXTENT_M:
        raise InvalidInputError(f"the point cloud spans only {spread * 1000:.2f} mm around its centroid",
                                "the points collapse to one spot: check the depth units (metres) and the segmentation")
    return arr.astype(np.float32)


def resample_cloud(cloud: np.ndarray, num_points: int, rng: np.random.Generator) -> np.ndarray:
    """Exactly ``num_points`` points: a random subset if there are more, with repeats if fewer.

    Repeats keep every observed point at least once and add duplicates, which PointNet++'s
    max-pooling ignores, so a sparse cloud is not distorted.
    """
    n = cloud.shape[0]
    if n == num_points:
        return cloud
    if n > num_points:
        return cloud[rng.choice(n, num_points, replace=False)]
    extra = rng.choice(n, num_points - n, replace=True)
    return np.concatenate([cloud, cloud[extra]], axis=0)
