"""A folder of the user's own meshes for the benchmark's real suite (``bench run --mesh-dir DIR``).

    DIR/
      kettle_01/
        mesh.stl                 the object (any of objects/mesh_io.MESH_SUFFIXES)
        parts/handle.stl         one mesh per named part, same units and frame (optional)
        parts/spout.stl
        object.json              optional: {"category": "kettle", "scale": 0.001}

Each sub-folder is one object, named ``user/<sub-folder>``; its category is object.json's, else
the sub-folder's name without a trailing ``_<digits>`` / ``-<digits>`` ("kettle_01" -> "kettle").
Parts are labelled as `run --mesh ... --part NAME=FILE` labels them (objects/importer.py), so
the asked parts are the part files' names plus the importer's catch-all part. Every object is
imported when the trials are built, so a bad file is a clear error before any trial runs.
Links are refused (a folder of meshes is read, never followed elsewhere); object.json is JSON
with those two keys only.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from ovgrasp_studio.errors import InvalidInputError, NotFoundError

EXAMPLE = "DIR/kettle_01/mesh.stl, DIR/kettle_01/parts/handle.stl, DIR/kettle_01/object.json"
MAX_JSON_BYTES = 16 * 1024
_TRAILING_INDEX = re.compile(r"[_-]\d+$")


@dataclass(frozen=True)
class UserObject:
    name: str                     # the sub-folder's name
    category: str
    mesh: Path
    part_files: dict[str, Path]
    scale: float
    parts: tuple[str, ...]        # the imported model's part names (the part files' and the catch-all)

    def source_args(self) -> dict:
        """Source.mesh's arguments, JSON-able (a trial carries them to its worker)."""
        return {"path": str(self.mesh), "parts": {k: str(v) for k, v in self.part_files.items()}, "scale": self.scale}


def _no_link(path: Path) -> Path:
    if path.is_symlink():
        raise InvalidInputError(f"{path} is a link; the mesh folder is read without following links",
                                hint="copy the file into the folder instead")
    return path


def _settings(folder: Path) -> dict:
    path = folder / "object.json"
    if not path.exists():
        return {}
    _no_link(path)
    if path.stat().st_size > MAX_JSON_BYTES:
        raise InvalidInputError(f"{path} is {path.stat().st_size} bytes: not an object.json",
                                hint='write e.g. {"category": "kettle", "scale": 0.001}')
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"{path} is not JSON: {str(exc).splitlines()[0]}",
                                hint='write e.g. {"category": "kettle", "scale": 0.001}') from exc
    if not isinstance(data, dict) or set(data) - {"category", "scale"}:
        raise InvalidInputError(f"{path} may hold only 'category' and 'scale'",
                                hint='write e.g. {"category": "kettle", "scale": 0.001}')
    if "category" in data and not (isinstance(data["category"], str) and data["category"].strip()):
        raise InvalidInputError(f"{path}: 'category' must be a word, e.g. \"kettle\"")
    if "scale" in data and (isinstance(data["scale"], bool) or not isinstance(data["scale"], (int, float))
                            or not 0 < data["scale"] < 1e3):
        raise InvalidInputError(f"{path}: 'scale' must be a positive number (file units -> metres)",
                                hint="e.g. 0.001 for a mesh in millimetres")
    return data


def _meshes(folder: Path, stem: str | None = None) -> list[Path]:
    from ovgrasp_studio.objects.mesh_io import MESH_SUFFIXES

    return sorted(p for p in folder.iterdir() if p.suffix.lower() in MESH_SUFFIXES
                  and (stem is None or p.stem == stem))


def read_object(folder: Path) -> UserObject:
    from ovgrasp_studio.objects.importer import import_mesh
    from ovgrasp_studio.pipeline.source import check_part_name

    meshes = [_no_link(p) for p in _meshes(folder, "mesh")]
    if len(meshes) != 1:
        raise InvalidInputError(f"{folder} holds {len(meshes)} files named mesh.<ext>; one object mesh is needed",
                                hint=f"lay the folder out as {EXAMPLE}")
    parts_folder = folder / "parts"
    part_files = {}
    if parts_folder.exists():
        _no_link(parts_folder)
        for p in _meshes(parts_folder):
            part_files[check_part_name(p.stem)] = _no_link(p)
    settings = _settings(folder)
    scale = float(settings.get("scale", 1.0))
    category = settings.get("category") or _TRAILING_INDEX.sub("", folder.name)
    try:
        model = import_mesh(meshes[0], scale=scale, parts=part_files or None)
    except InvalidInputError as exc:
        raise InvalidInputError(f"{folder.name}: {exc.message}", hint=exc.hint) from None
    return UserObject(name=folder.name, category=category.strip().lower(), mesh=meshes[0].resolve(),
                      part_files={k: v.resolve() for k, v in part_files.items()}, scale=scale,
                      parts=tuple(model.part_names))


def read_mesh_dir(path) -> list[UserObject]:
    """Every object of the folder (sorted by name), imported and checked."""
    root = Path(path).expanduser()
    if not root.is_dir():
        raise NotFoundError(f"no mesh folder at {root}", hint=f"lay it out as {EXAMPLE}")
    _no_link(root)
    folders = sorted(p for p in root.iterdir() if p.is_dir() or p.is_symlink())
    if not folders:
        raise InvalidInputError(f"{root} holds no object folder", hint=f"lay it out as {EXAMPLE}")
    return [read_object(_no_link(f)) for f in folders]
