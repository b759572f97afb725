"""The object record every layer above shares: a mesh whose faces carry part labels.

Object frame: metres, +z up in the object's resting pose, the lowest vertex at z = 0,
x/y centred on the axis-aligned bounding box. A scene places objects by a 4x4 pose of
this frame in the world.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np
import trimesh

from ovgrasp_studio.errors import InvalidInputError


@dataclass(frozen=True, eq=False)
class ObjectModel:
    name: str                      # "category/NNN" for the library, free text for user meshes
    category: str
    mesh: trimesh.Trimesh          # watertight where the source allows it
    face_part: np.ndarray          # (F,) int32 index into part_names, one per mesh face
    part_names: tuple[str, ...]
    mass: float = 0.2              # kg
    friction: float = 0.8          # MuJoCo sliding friction coefficient
    split: str = "train"           # "train" | "test" | "packaged" | "user"
    source: str = "procedural"
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        faces = len(self.mesh.faces)
        if faces == 0:
            raise InvalidInputError(f"object {self.name!r} has an empty mesh (0 faces)")
        if self.face_part.shape != (faces,):
            raise InvalidInputError(
                f"object {self.name!r}: face_part has shape {self.face_part.shape}, expected ({faces},)"
            )
        if len(self.part_names) == 0 or self.face_part.min() < 0 or self.face_part.max() >= len(self.part_names):
            raise InvalidInputError(f"object {self.name!r}: face labels do not index part_names {self.part_names}")
        if not (self.mass > 0 and np.isfinite(self.mass)):
            raise InvalidInputError(f"object {self.name!r}: mass must be positive, got {self.mass}")

    @property
    def mesh_hash(self) -> str:
        """sha256 of vertices and faces: the key of every on-disk cache derived from the mesh."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.mesh.vertices, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(self.mesh.faces, dtype=np.int64).tobytes())
        return h.hexdigest()

    def part_id(self, part: str) -> int:
        try:
            return self.part_names.index(part)
        except ValueError:
            raise InvalidInputError(
                f"object {self.name!r} has no part {part!r}", hint=f"its parts are {', '.join(self.part_names)}"
            ) from None

    def part_mesh(self, part: str) -> trimesh.Trimesh:
        faces = np.flatnonzero(self.face_part == self.part_id(part))
        return self.mesh.submesh([faces], append=True)

    def sample_surface(self, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """n area-uniform surface points: (points (n,3), normals (n,3), part ids (n,))."""
        points, face_idx = trimesh.sample.sample_surface(self.mesh, n, seed=seed)
        normals = self.mesh.face_normals[face_idx]
        return points.astype(np.float32), normals.astype(np.float32), self.face_part[face_idx].astype(np.int32)

    def label_points(self, points: np.ndarray) -> np.ndarray:
        """Part id of the nearest mesh face for each point (object frame)."""
        _, _, face_idx = trimesh.proximity.closest_point(self.mesh, np.asarray(points, dtype=np.float64))
        return self.face_part[face_idx].astype(np.int32)
