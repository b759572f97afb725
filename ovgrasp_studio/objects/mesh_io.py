"""Read a triangle mesh file (OBJ/STL/GLB/GLTF/PLY/OFF) into one trimesh, with clear errors.

Faces keep the file's order (after triangulating polygons and concatenating a scene's
geometries in order), so per-face labels given alongside the file line up with them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from ovgrasp_studio.errors import InvalidInputError, NotFoundError

MESH_SUFFIXES = (".obj", ".stl", ".glb", ".gltf", ".ply", ".off")


def read_mesh(path: str | Path, what: str = "mesh") -> trimesh.Trimesh:
    path = Path(path)
    if not path.is_file():
        raise NotFoundError(f"{what} file {str(path)!r} does not exist", hint="check the path")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InvalidInputError(f"{what} file {path.name!r} has an unsupported type {suffix or '(none)'}",
                                hint=f"use one of {', '.join(MESH_SUFFIXES)}")
    try:
        loaded = trimesh.load(str(path), file_type=suffix[1:], process=False, force="mesh")
    except Exception as error:  # trimesh raises many types for garbage input
        raise InvalidInputError(f"{what} file {path.name!r} could not be read as {suffix[1:].upper()}: {error}",
                                hint="check that it is a valid mesh file (open it in a mesh viewer)") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0 or len(loaded.vertices) < 3:
        raise InvalidInputError(f"{what} file {path.name!r} contains no triangles",
                                hint="a point cloud or an empty/text file is not a mesh; export faces too")
    if not np.isfinite(loaded.vertices).all():
        raise InvalidInputError(f"{what} file {path.name!r} has NaN or infinite vertex coordinates",
                                hint="repair the mesh before importing")
    # Merge duplicate vertices (UV/normal seams) so edges are shared; faces keep their order.
    mesh = trimesh.Trimesh(np.asarray(loaded.vertices, dtype=np.float64), np.asarray(loaded.faces, dtype=np.int64),
                           process=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    if mesh.area <= 0:
        raise InvalidInputError(f"{what} file {path.name!r} has only degenerate (zero-area) triangles",
                                hint="export the mesh with real faces")
    return mesh


def to_object_frame(mesh: trimesh.Trimesh) -> np.ndarray:
    """Translate ``mesh`` in place into the object frame (lowest vertex at z = 0, xy centred
    on the bounding box); returns the translation applied."""
    lo, hi = mesh.bounds
    offset = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    mesh.apply_translation(offset)
    return offset


UP_AXES = {
    "z": np.eye(3),
    "y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),   # +y up -> +z up (rotate +90 deg about x)
    "x": np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]),   # +x up -> +z up (rotate -90 deg about y)
}


def up_rotation(up: str) -> np.ndarray:
    try:
        return UP_AXES[up]
    except KeyError:
        raise InvalidInputError(f"unknown up axis {up!r}", hint="use 'z', 'y' or 'x'") from None
