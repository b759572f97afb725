"""Local geometry of a point cloud: PCA normals and the typical point spacing."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def neighbourhoods(points: np.ndarray, k: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """(distances (N,k), indices (N,k)) of each point's k nearest neighbours, itself first."""
    k = int(min(k, len(points)))
    dist, idx = cKDTree(points).query(points, k=k)
    return dist.reshape(len(points), k), idx.reshape(len(points), k)


def estimate_normals(points: np.ndarray, k: int = 16, idx: np.ndarray | None = None) -> np.ndarray:
    """Unit normals (N,3) float32 as the least-variance axis of each k-neighbourhood (unoriented)."""
    p = np.asarray(points, dtype=np.float64)
    if idx is None:
        _, idx = neighbourhoods(p, k)
    nb = p[idx] - p[idx].mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", nb, nb)
    _, vecs = np.linalg.eigh(cov)                      # ascending eigenvalues
    n = vecs[:, :, 0]
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    return n.astype(np.float32)


def point_spacing(dist: np.ndarray) -> float:
    """Typical distance between surface samples, sqrt(area per point), from neighbourhoods() distances.

    A disk through the k-th neighbour holds k points, so the area per point is π r_k² / k; the
    median over points is robust to outliers. (The nearest-neighbour distance underestimates
    the gaps of randomly placed samples by about half.)
    """
    k = dist.shape[1] - 1
    if k < 1:
        return 0.0
    return float(np.median(dist[:, k]) * np.sqrt(np.pi / k))
