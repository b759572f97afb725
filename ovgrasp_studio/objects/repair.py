"""Make a labelled mesh watertight when that is cheap and safe.

Real meshes are often several pieces, some open where they meet another piece (a mug's
handle ends at the cup's wall; a bottle's cap and base are separate shells). Each open
piece gets its boundary loops capped by a fan from the loop's centroid, flat leftover
sheets are dropped, and the closed pieces are unioned with manifold3d. Face labels travel
through the union via manifold3d's per-triangle ``face_id``; a cap face takes the label
of the face whose boundary edge it closes. Only flat (planar) holes are capped; note that a
single-surface open cup would be closed at its mouth, so such meshes should skip repair.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import manifold3d as m3
import numpy as np
import trimesh

log = logging.getLogger(__name__)

MIN_PIECE_VOLUME = 1e-9      # m^3: pieces below this after capping are sheets, not solids
MAX_LOOP_NONPLANARITY = 0.05 # a hole is capped only if its loop is flat to 5% of its size


@dataclass(frozen=True)
class Repair:
    mesh: trimesh.Trimesh
    face_part: np.ndarray
    capped_holes: int
    dropped_sheets: int
    pieces: int


def _cap_boundaries(mesh: trimesh.Trimesh, labels: np.ndarray) -> tuple[trimesh.Trimesh, np.ndarray, int]:
    """Close every boundary loop of an open piece; returns the mesh, labels and loops capped."""
    edges = mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)            # directed, as in their faces
    owner = np.repeat(np.arange(len(mesh.faces)), 3)
    boundary = trimesh.grouping.group_rows(np.sort(edges, axis=1), require_count=1)
    if len(boundary) == 0:
        return mesh, labels, 0
    b_edges, b_owner = edges[boundary], owner[boundary]
    loops = trimesh.graph.connected_components(b_edges, min_len=3)
    vertices, faces, new_labels = [mesh.vertices], [mesh.faces], [labels]
    next_vertex = len(mesh.vertices)
    for loop in loops:
        in_loop = np.isin(b_edges[:, 0], loop)
        ring = mesh.vertices[np.unique(b_edges[in_loop])]
        centroid = ring.mean(axis=0)
        singular = np.linalg.svd(ring - centroid, compute_uv=False)
        size = np.ptp(ring, axis=0).max()
        if singular[-1] / np.sqrt(len(ring)) > MAX_LOOP_NONPLANARITY * size:
            return mesh, labels, -1          # a ragged, non-planar hole: a fan would fold over
        vertices.append(centroid[None])
        # Reversed boundary edge + centroid: consistent winding with the neighbouring face.
        faces.append(np.column_stack([b_edges[in_loop, 1], b_edges[in_loop, 0], np.full(in_loop.sum(), next_vertex)]))
        new_labels.append(labels[b_owner[in_loop]])
        next_vertex += 1
    capped = trimesh.Trimesh(np.vstack(vertices), np.vstack(faces), process=False)
    return capped, np.concatenate(new_labels), len(loops)


def _to_manifold(mesh: trimesh.Trimesh, face_ids: np.ndarray) -> m3.Manifold:
    return m3.Manifold(m3.Mesh(
        vert_properties=np.ascontiguousarray(mesh.vertices, dtype=np.float32),
        tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint32),
        face_id=np.ascontiguousarray(face_ids, dtype=np.uint32),
    ))


def close_and_union(mesh: trimesh.Trimesh, face_part: np.ndarray) -> Repair | None:
    """A watertight version of ``mesh`` with labels carried over, or None if that fails
    (non-manifold pieces, holes that are not simple loops)."""
    components = trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(mesh.faces)))
    solids, all_labels, capped_total, dropped, offset = [], [], 0, 0, 0
    for faces in components:
        piece = mesh.submesh([faces], append=True)
        piece.merge_vertices()
        labels = face_part[faces]
        piece, labels, capped = _cap_boundaries(piece, labels)
        if capped < 0:
            log.info("repair: a hole is not planar; leaving the mesh open")
            return None
        capped_total += capped
        if not piece.is_watertight:
            log.info("repair: a piece stays open after capping (%d faces)", len(piece.faces))
            return None
        with np.errstate(invalid="ignore", divide="ignore"):   # trimesh divides by a zero volume
            volume = float(piece.volume)
        if abs(volume) < MIN_PIECE_VOLUME:
            dropped += 1
            continue
        if volume < 0:
            piece.invert()
        solid = _to_manifold(piece, np.arange(offset, offset + len(piece.faces)))
        if solid.status() != m3.Error.NoError or solid.is_empty():
            log.info("repair: manifold3d rejected a piece (%s)", solid.status())
            return None
        solids.append(solid)
        all_labels.append(labels)
        offset += len(piece.faces)
    if not solids:
        return None
    union = m3.Manifold.batch_boolean(solids, m3.OpType.Add)
    out = union.to_mesh()
    labels = np.concatenate(all_labels)[np.asarray(out.face_id, dtype=np.int64)]
    result = trimesh.Trimesh(np.asarray(out.vert_properties, dtype=np.float64)[:, :3],
                             np.asarray(out.tri_verts, dtype=np.int64), process=False)
    if not result.is_watertight:
        return None
    return Repair(result, labels.astype(np.int32), capped_total, dropped, len(union.decompose()))
