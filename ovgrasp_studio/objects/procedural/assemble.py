"""Union part solids into one watertight mesh whose every face remembers its part.

manifold3d tags each input solid with an original id (``as_original``); after the union,
``run_original_id`` says which input each run of output triangles came from. Faces inside
the overlap of two parts vanish in the union, so the labels are exactly the visible
surface of each part.
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np
import trimesh

from ovgrasp_studio.errors import InvalidInputError


def union_with_labels(parts: list[tuple[str, m3.Manifold]], part_names: tuple[str, ...]) -> tuple[trimesh.Trimesh, np.ndarray]:
    """(mesh, face_part) for the union of named solids; face_part indexes part_names."""
    tagged, id_to_part = [], {}
    for part, solid in parts:
        if part not in part_names:
            raise InvalidInputError(f"part {part!r} is not one of {part_names}")
        if solid.is_empty():
            raise InvalidInputError(f"part {part!r} is an empty solid")
        solid = solid.as_original()
        id_to_part[solid.original_id()] = part_names.index(part)
        tagged.append(solid)
    union = m3.Manifold.batch_boolean(tagged, m3.OpType.Add)
    if len(union.decompose()) != 1:
        raise InvalidInputError(f"parts {[p for p, _ in parts]} do not form one connected solid")
    out = union.to_mesh()
    vertices = np.asarray(out.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(out.tri_verts, dtype=np.int64)
    run_start = np.asarray(out.run_index, dtype=np.int64) // 3
    face_part = np.empty(len(faces), dtype=np.int32)
    for i, original in enumerate(np.asarray(out.run_original_id)):
        face_part[run_start[i]:run_start[i + 1]] = id_to_part[int(original)]
    return trimesh.Trimesh(vertices, faces, process=False), face_part


def object_frame_offset(vertices: np.ndarray) -> np.ndarray:
    """Translation that puts the lowest vertex at z = 0 and the xy bounding box centre at 0."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    return -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
