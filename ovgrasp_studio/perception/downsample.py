"""Downsampling a cloud to a fixed size (farthest-point sampling) or a voxel grid."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.cloud import PointCloud

DEFAULT_N_POINTS = 4096  # the paper's input size for the generator


def farthest_point_indices(points: np.ndarray, n: int, rng: np.random.Generator | int = 0) -> np.ndarray:
    """``n`` distinct indices by farthest-point sampling from a seeded random start.

    Each step picks the point farthest from everything picked so far (O(N n) time,
    O(N) memory). Picked points are marked so that duplicate coordinates never make
    it pick the same index twice.
    """
    points = np.asarray(points, dtype=np.float32)
    N = len(points)
    if not 1 <= n <= N:
        raise InvalidInputError(f"farthest-point sampling needs 1 <= n <= {N} points, got n = {n}")
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    # Separate contiguous coordinate arrays: three fused passes beat one (N, 3) reduction.
    x, y, z = (np.ascontiguousarray(points[:, i]) for i in range(3))
    chosen = np.empty(n, dtype=np.int64)
    min_d = np.full(N, np.inf, dtype=np.float32)
    d, tmp = np.empty(N, dtype=np.float32), np.empty(N, dtype=np.float32)
    i = int(rng.integers(N))
    for k in range(n):
        chosen[k] = i
        np.subtract(x, x[i], out=d)
        np.multiply(d, d, out=d)
        np.subtract(y, y[i], out=tmp)
        np.multiply(tmp, tmp, out=tmp)
        d += tmp
        np.subtract(z, z[i], out=tmp)
        np.multiply(tmp, tmp, out=tmp)
        d += tmp
        np.minimum(min_d, d, out=min_d)
        min_d[i] = -1.0  # never again, even if other points share its coordinates
        i = int(np.argmax(min_d))
    return chosen


def farthest_point_sample(cloud: PointCloud, n: int = DEFAULT_N_POINTS, *, rng: np.random.Generator | int = 0,
                          allow_repeats: bool = False) -> PointCloud:
    """Exactly ``n`` points spread over the cloud.

    A cloud with fewer than ``n`` points is an error unless ``allow_repeats``: then all its
    points are kept and the rest drawn again at random (with replacement).
    """
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    if n < 1:
        raise InvalidInputError(f"number of points must be positive, got {n}")
    N = len(cloud)
    if N < n:
        if not allow_repeats:
            raise InvalidInputError(
                f"cannot downsample {N} points to {n}: the cloud has too few points",
                hint="move the camera closer, raise the image resolution, ask for fewer points, "
                     "or allow repeated points (allow_repeats=True)",
            )
        index = np.concatenate([rng.permutation(N), rng.integers(0, N, n - N)])
        return cloud.subset(index, min_points=min(cloud.min_points, n))
    return cloud.subset(farthest_point_indices(cloud.points, n, rng), min_points=min(cloud.min_points, n))


def voxel_indices(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """One index per occupied voxel: the point nearest its voxel's mean (so attributes stay real)."""
    if not (np.isfinite(voxel_size) and voxel_size > 0):
        raise InvalidInputError(f"voxel size must be a positive length in metres, got {voxel_size}")
    points = np.asarray(points, dtype=np.float64)
    keys = np.floor((points - points.min(axis=0)) / voxel_size).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    means = np.stack([np.bincount(inverse, weights=points[:, i]) for i in range(3)], axis=1) / counts[:, None]
    dist = np.linalg.norm(points - means[inverse], axis=1)
    # Sort by (voxel, distance) and take the first of each voxel.
    order = np.lexsort((dist, inverse))
    first = np.ones(len(order), dtype=bool)
    first[1:] = inverse[order][1:] != inverse[order][:-1]
    return np.sort(order[first])


def voxel_downsample(cloud: PointCloud, voxel_size: float, *, min_points: int | None = None) -> PointCloud:
    return cloud.subset(voxel_indices(cloud.points, voxel_size), min_points=min_points)


def downsample(cloud: PointCloud, n: int = DEFAULT_N_POINTS, *, method: str = "fps", voxel_size: float | None = None,
               rng: np.random.Generator | int = 0, allow_repeats: bool = False) -> PointCloud:
    """``method`` "fps": exactly n points; "voxel": one point per ``voxel_size`` cube, then FPS to n if more remain."""
    if method == "fps":
        return farthest_point_sample(cloud, n, rng=rng, allow_repeats=allow_repeats)
    if method == "voxel":
        if voxel_size is None:
            raise InvalidInputError("voxel downsampling needs voxel_size (metres)", hint="e.g. voxel_size=0.003")
        thinned = voxel_downsample(cloud, voxel_size, min_points=1)
        return farthest_point_sample(thinned, n, rng=rng, allow_repeats=allow_repeats)
    raise InvalidInputError(f"unknown downsampling method {method!r}", hint="use 'fps' or 'voxel'")
