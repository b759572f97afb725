"""Real meshes shipped inside registry packages (pybullet's data, robosuite's assets).

Each entry says where its file lives inside an installed package, how to bring it into the
object frame (scale to metres, which axis is up), and how to derive part labels where the
source allows it. A package that is not installed simply hides its entries.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ovgrasp_studio.errors import NotFoundError
from ovgrasp_studio.objects.labeling import label_faces_by_nearest, points_in_hulls
from ovgrasp_studio.objects.mesh_io import read_mesh, to_object_frame, up_rotation
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.objects.repair import close_and_union

# A labeller gets the package root, the source->object-frame 4x4 transform and the mesh in
# the object frame; it returns one part index per face.
Labeller = Callable[[Path, np.ndarray, trimesh.Trimesh], np.ndarray]


@dataclass(frozen=True)
class PackagedSpec:
    name: str                      # "packaged/<package>_<thing>"
    category: str
    parts: tuple[str, ...]
    package: str                   # importable top-level package holding the file
    relpath: str                   # file path inside the package
    scale: float                   # source units -> metres
    up: str                        # source axis that points up
    density: float                 # kg/m^3, used when the mesh is watertight
    mass: float                    # kg, used when it is not (volume undefined)
    friction: float
    license: str
    labeller: Labeller | None = None


def package_root(package: str) -> Path | None:
    """Folder of an installed package, found without importing it (robosuite's import is heavy)."""
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(list(spec.submodule_search_locations)[0])


def source_path(spec: PackagedSpec) -> Path | None:
    root = package_root(spec.package)
    path = root / spec.relpath if root else None
    return path if path is not None and path.is_file() else None


def _obj_objects(path: Path) -> list[tuple[str, trimesh.Trimesh]]:
    """The ``o`` objects of a simple OBJ file as separate meshes (trimesh merges them)."""
    vertices, objects = [], []
    for line in path.read_text(errors="replace").splitlines():
        fields = line.split()
        if not fields:
            continue
        if fields[0] == "v":
            vertices.append([float(x) for x in fields[1:4]])
        elif fields[0] == "o":
            objects.append((fields[1] if len(fields) > 1 else f"object{len(objects)}", []))
        elif fields[0] == "f":
            if not objects:
                objects.append(("object0", []))
            idx = [int(f.split("/")[0]) for f in fields[1:]]
            idx = [i - 1 if i > 0 else len(vertices) + i for i in idx]
            objects[-1][1].extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    v = np.asarray(vertices, dtype=np.float64)
    return [(name, trimesh.Trimesh(v, np.asarray(faces), process=True)) for name, faces in objects if faces]


def _pybullet_mug_labels(root: Path, transform: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """mug_col.obj holds 6 convex collision pieces: the first is the body, the other five
    (named handle_col*) the handle. Each visual face takes the piece it is nearest to; body
    faces in the top 1 cm become the rim."""
    named = _obj_objects(root / "objects" / "mug_col.obj")
    pieces = [piece.copy() for _, piece in named]
    for piece in pieces:
        piece.apply_transform(transform)
    handle_piece = np.array([name.startswith("handle") for name, _ in named])
    nearest, _ = label_faces_by_nearest(mesh, pieces)
    # The body piece is a solid convex cylinder: the cup's inside lies within it, yet can be
    # nearer the handle pieces' buried ends. Faces inside the body piece are body.
    in_body = points_in_hulls([p for p, h in zip(pieces, handle_piece) if not h], mesh.triangles_center, margin=-0.001)
    is_handle = handle_piece[nearest] & ~in_body
    top = mesh.bounds[1, 2]
    rim = ~is_handle & (mesh.triangles_center[:, 2] > top - 0.01)
    # parts = ("handle", "body", "rim")
    return np.where(is_handle, 0, np.where(rim, 2, 1)).astype(np.int32)


def _robosuite_bottle_labels(root: Path, transform: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """bottle.obj's radius profile (read from its vertices): body r = 2.96 cm up to 14.1 cm,
    a shoulder, the neck r = 1.33 cm from 14.1 to 15.1 cm, then a 9 mm cap."""
    z = mesh.triangles_center[:, 2]
    # parts = ("body", "neck", "cap")
    return np.where(z > 0.151, 2, np.where(z > 0.141, 1, 0)).astype(np.int32)


_RS = "models/assets/objects/meshes"
PACKAGED: dict[str, PackagedSpec] = {s.name: s for s in [
    PackagedSpec("packaged/pybullet_mug", "mug", ("handle", "body", "rim"), "pybullet_data", "objects/mug.obj",
                 1.0, "z", 2300.0, 0.30, 0.9, "zlib (pybullet)", _pybullet_mug_labels),
    PackagedSpec("packaged/pybullet_duck", "duck", ("body",), "pybullet_data", "duck.obj",
                 0.05, "y", 300.0, 0.05, 1.0, "zlib (pybullet)"),
    PackagedSpec("packaged/robosuite_bottle", "bottle", ("body", "neck", "cap"), "robosuite", f"{_RS}/bottle.obj",
                 1.0, "z", 600.0, 0.35, 0.8, "MIT (robosuite)", _robosuite_bottle_labels),
    PackagedSpec("packaged/robosuite_can", "can", ("body",), "robosuite", f"{_RS}/can.obj",
                 1.0, "z", 1000.0, 0.15, 0.8, "MIT (robosuite)"),
    PackagedSpec("packaged/robosuite_cereal", "box", ("body",), "robosuite", f"{_RS}/cereal.obj",
                 1.0, "z", 300.0, 0.13, 0.8, "MIT (robosuite)"),
    PackagedSpec("packaged/robosuite_milk", "carton", ("body",), "robosuite", f"{_RS}/milk.obj",
                 1.0, "z", 1000.0, 0.26, 0.8, "MIT (robosuite)"),
    PackagedSpec("packaged/robosuite_lemon", "lemon", ("body",), "robosuite", f"{_RS}/lemon.obj",
                 1.0, "z", 900.0, 0.035, 1.0, "MIT (robosuite)"),
    PackagedSpec("packaged/robosuite_bread", "bread", ("body",), "robosuite", f"{_RS}/bread.obj",
                 1.0, "z", 250.0, 0.04, 1.0, "MIT (robosuite)"),
]}


def available() -> list[PackagedSpec]:
    """Entries whose package and file are installed (cheap: file checks only)."""
    return [spec for spec in PACKAGED.values() if source_path(spec) is not None]


def load_packaged(name: str) -> ObjectModel:
    spec = PACKAGED.get(name)
    if spec is None:
        raise NotFoundError(f"no packaged object {name!r}", hint=f"packaged objects are {', '.join(PACKAGED)}")
    path = source_path(spec)
    if path is None:
        raise NotFoundError(f"{name} needs {spec.relpath} from the Python package {spec.package!r}, which is not installed",
                            hint=f"install it (see requirements.txt), e.g. pip install {spec.package.split('_')[0]}")
    mesh = read_mesh(path, what=name)
    transform = np.eye(4)
    transform[:3, :3] = up_rotation(spec.up) * spec.scale
    mesh.apply_transform(transform)
    offset = to_object_frame(mesh)
    transform[:3, 3] += offset
    meta = {"display_name": spec.category, "license": spec.license, "scale": spec.scale, "up": spec.up,
            "file": str(path)}
    if not mesh.is_watertight:
        # Repair before labelling, so the labeller sees the final faces (the union splits some).
        repaired = close_and_union(mesh, np.zeros(len(mesh.faces), dtype=np.int32))
        if repaired is not None:
            mesh = repaired.mesh
            transform[:3, 3] += to_object_frame(mesh)   # unchanged unless a dropped sheet was lowest
            meta["repair"] = (f"capped {repaired.capped_holes} holes, dropped {repaired.dropped_sheets} flat sheets, "
                              f"unioned into {repaired.pieces} solid(s)")
    if spec.labeller is not None:
        face_part = spec.labeller(package_root(spec.package), transform, mesh)
    else:
        face_part = np.zeros(len(mesh.faces), dtype=np.int32)
    watertight = bool(mesh.is_watertight)
    meta["watertight"] = watertight
    mass = float(mesh.volume * spec.density) if watertight and mesh.volume > 0 else spec.mass
    return ObjectModel(
        name=name, category=spec.category, mesh=mesh, face_part=face_part, part_names=spec.parts,
        mass=mass, friction=spec.friction, split="packaged", source=f"{spec.package}:{spec.relpath}",
        meta=meta,
    )
