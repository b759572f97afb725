"""Label a mesh's faces by the nearest of several part surfaces.

Uses open3d's RaycastingScene closest-point query (exact point-to-triangle distance, one
geometry per part), which needs no spatial-index package.
"""

from __future__ import annotations

import numpy as np
import trimesh


def nearest_part(points: np.ndarray, parts: list[trimesh.Trimesh]) -> tuple[np.ndarray, np.ndarray]:
    """(index of the nearest part (N,), distance to it (N,)) for each point."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    geometry_to_part = {}
    for index, part in enumerate(parts):
        gid = scene.add_triangles(o3d.core.Tensor(np.asarray(part.vertices, dtype=np.float32)),
                                  o3d.core.Tensor(np.asarray(part.faces, dtype=np.uint32)))
        geometry_to_part[gid] = index
    query = o3d.core.Tensor(np.asarray(points, dtype=np.float32))
    result = scene.compute_closest_points(query)
    gids = result["geometry_ids"].numpy().astype(np.int64)
    closest = result["points"].numpy().astype(np.float64)
    labels = np.vectorize(geometry_to_part.__getitem__, otypes=[np.int64])(gids)
    return labels, np.linalg.norm(closest - np.asarray(points, dtype=np.float64), axis=1)


def label_faces_by_nearest(mesh: trimesh.Trimesh, parts: list[trimesh.Trimesh]) -> tuple[np.ndarray, np.ndarray]:
    """Per face of ``mesh``: nearest part index and the centroid's distance to that part."""
    return nearest_part(mesh.triangles_center, parts)


def points_in_hulls(hulls: list[trimesh.Trimesh], points: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(N,) bool: which points lie inside any convex hull, deeper than ``margin`` (a negative
    margin grows the hulls). Half-space test: exact for convex meshes, no spatial index."""
    points = np.asarray(points, dtype=np.float64)
    inside = np.zeros(len(points), dtype=bool)
    for hull in hulls:
        normals = hull.face_normals
        offsets = np.einsum("ij,ij->i", normals, hull.triangles[:, 0])
        inside |= (points @ normals.T - offsets < -margin).all(axis=1)
    return inside


def nearest_face(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N,) index of the mesh face nearest each point (what trimesh's closest_point gives,
    without needing the rtree package): ``obj.face_part[nearest_face(obj.mesh, p)]`` labels points."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
    result = scene.compute_closest_points(o3d.core.Tensor(np.asarray(points, dtype=np.float32).reshape(-1, 3)))
    return result["primitive_ids"].numpy().astype(np.int64)
