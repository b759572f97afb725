"""What a run starts from: a library object, a user's mesh (simulated), or a sensor cloud.

Mesh and cloud files are copied into the session (`inputs/`) with their sha256, so a
session stays reproducible after the user's file changes or moves.
"""

from __future__ import annotations

import hashlib
import shutil
from dataclasses import dataclass
from pathlib import Path

from ovgrasp_studio.errors import InvalidInputError, NotFoundError


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _existing(path) -> Path:
    path = Path(path).expanduser()
    if not path.is_file():
        raise NotFoundError(f"no such file: {path}", hint="check the path (relative paths start at the current folder)")
    return path.resolve()


@dataclass(frozen=True)
class Source:
    kind: str                  # "object" | "mesh" | "points"
    inputs: dict               # JSON-able, hashed into every stage

    @property
    def has_ground_truth(self) -> bool:
        """Simulation and part ground truth exist for meshes, not for sensor clouds."""
        return self.kind != "points"

    @property
    def table_z(self) -> float | None:
        """World height of the table the object stands on: our observations render one at z = 0
        (perception.scene); a user's sensor cloud has no known support plane."""
        from ovgrasp_studio.simulation.table import TABLE_TOP_Z

        return None if self.kind == "points" else TABLE_TOP_Z

    @property
    def label(self) -> str:
        return self.inputs.get("object") or Path(self.inputs.get("mesh") or self.inputs.get("points")).stem

    @classmethod
    def library(cls, name: str) -> "Source":
        from ovgrasp_studio.objects.library import load_object

        obj = load_object(name)   # unknown names fail here, before a session exists
        return cls("object", {"source": "object", "object": obj.name, "mesh_hash": obj.mesh_hash})

    @classmethod
    def mesh(cls, path, parts: dict[str, str] | None = None, scale: float = 1.0) -> "Source":
        from ovgrasp_studio.objects.importer import import_mesh

        mesh = _existing(path)
        part_paths = {name: _existing(p) for name, p in (parts or {}).items()}
        import_mesh(mesh, scale=scale, parts=part_paths or None)   # validate now: a clear error, no session
        return cls("mesh", {"source": "mesh", "mesh": str(mesh), "scale": scale,
                            "parts": {k: str(v) for k, v in part_paths.items()},
                            "sha256": {"mesh": _sha256(mesh), **{k: _sha256(v) for k, v in part_paths.items()}}})

    @classmethod
    def points(cls, path) -> "Source":
        from ovgrasp_studio.perception.io import read_cloud

        cloud_path = _existing(path)
        read_cloud(cloud_path)   # validate now
        return cls("points", {"source": "points", "points": str(cloud_path), "sha256": _sha256(cloud_path)})

    def copy_into(self, session) -> None:
        """Keep the user's files with the session; inputs then point at the copies."""
        folder = session.path / "inputs"
        for key in ("mesh", "points"):
            if key in self.inputs:
                folder.mkdir(exist_ok=True)
                target = folder / Path(self.inputs[key]).name
                shutil.copyfile(self.inputs[key], target)
                session.manifest["inputs"][f"{key}_copy"] = str(target.relative_to(session.path))
        copies = {}
        for name, path in self.inputs.get("parts", {}).items():
            target = folder / f"part-{name}{Path(path).suffix}"
            shutil.copyfile(path, target)
            copies[name] = str(target.relative_to(session.path))
        if copies:
            session.manifest["inputs"]["parts_copy"] = copies

    def object_model(self, session_path=None):
        """The ObjectModel behind the run (None for sensor clouds).

        With ``session_path`` a user mesh is read from the session's own copies, so the
        session does not depend on the user's files staying where they were.
        """
        if self.kind == "object":
            from ovgrasp_studio.objects.library import load_object

            return load_object(self.inputs["object"])
        if self.kind == "mesh":
            from ovgrasp_studio.objects.importer import import_mesh

            mesh, parts = self.inputs["mesh"], dict(self.inputs.get("parts") or {})
            if session_path is not None and "mesh_copy" in self.inputs:
                mesh = Path(session_path) / self.inputs["mesh_copy"]
                parts = {k: Path(session_path) / v for k, v in self.inputs.get("parts_copy", {}).items()}
            return import_mesh(mesh, scale=self.inputs["scale"], parts=parts or None)
        return None

    @classmethod
    def from_inputs(cls, inputs: dict) -> "Source":
        kind = inputs.get("source")
        if kind not in ("object", "mesh", "points"):
            raise InvalidInputError(f"session inputs have no valid source ({kind!r})")
        return cls(kind, dict(inputs))
