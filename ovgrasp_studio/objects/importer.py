"""Import a user's mesh as an ObjectModel, with part labels from part meshes or a label file.

The mesh is scaled, turned so its ``up_axis`` points along +z, and moved into the object
frame (lowest vertex at z = 0, xy centred). Part meshes are in the same units and frame as
the main mesh and are transformed with it; each face of the main mesh takes the part
whose surface is nearest, and faces farther than ``max_part_distance`` from every part get
the catch-all part ("body", or "rest" if a part is already called "body").
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.objects.labeling import label_faces_by_nearest
from ovgrasp_studio.objects.mesh_io import read_mesh, to_object_frame, up_rotation
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.objects.repair import close_and_union

MIN_SIZE, MAX_SIZE = 0.01, 1.0        # m: graspable objects; outside this the scale is wrong
DEFAULT_DENSITY = 500.0               # kg/m^3 (plastic/wood-like) when no mass is given
DEFAULT_MASS = 0.2                    # kg, when the mesh is open and has no volume


def _check_size(extent: float, scale: float, path: Path) -> None:
    if MIN_SIZE <= extent <= MAX_SIZE:
        return
    raw = extent / scale
    # Suggest the common unit conversion that brings the object to a graspable size.
    suggestions = [s for s in (1.0, 0.1, 0.01, 0.001, 0.0254, 10.0, 100.0) if MIN_SIZE <= raw * s <= MAX_SIZE]
    suggest = f"try scale={suggestions[0]:g}" if suggestions else \
        f"choose a scale so that its largest side ({raw:g} file units) becomes 0.01-1 m"
    size = "larger than 1 m" if extent > MAX_SIZE else "smaller than 1 cm"
    raise InvalidInputError(
        f"{path.name} is {extent:.4g} m across after scale={scale:g}, {size}: that is not a graspable object",
        hint=f"{suggest} (mesh units are converted to metres by the scale)",
    )


def _read_face_labels(path: Path, n_faces: int, part_names: Sequence[str] | None):
    if not path.is_file():
        raise NotFoundError(f"face label file {str(path)!r} does not exist", hint="check the path")
    if path.suffix.lower() == ".npy":
        try:
            raw = np.load(path, allow_pickle=False)
        except ValueError as error:
            raise InvalidInputError(f"{path.name} is not a plain .npy array ({error})",
                                    hint="save labels with np.save(path, int_or_str_array)") from None
    else:
        raw = np.array([line.strip() for line in path.read_text(errors="replace").splitlines() if line.strip()])
    raw = np.asarray(raw).reshape(-1)
    if len(raw) != n_faces:
        raise InvalidInputError(f"{path.name} has {len(raw)} labels but the mesh has {n_faces} faces",
                                hint="give exactly one label per triangle, in the file's face order")
    if raw.dtype.kind in "iu" or (raw.dtype.kind == "U" and all(s.lstrip("-").isdigit() for s in raw)):
        ids = raw.astype(np.int64)
        if ids.min() < 0:
            raise InvalidInputError(f"{path.name} has negative part ids", hint="use ids 0, 1, 2, ...")
        n_parts = int(ids.max()) + 1
        names = tuple(part_names) if part_names else tuple(f"part{k}" for k in range(n_parts))
        if len(names) < n_parts:
            raise InvalidInputError(f"{path.name} uses part ids up to {n_parts - 1} but only {len(names)} part names were given",
                                    hint="give one name per part id")
        return ids.astype(np.int32), names
    if raw.dtype.kind != "U":
        raise InvalidInputError(f"{path.name} holds {raw.dtype} values", hint="use integer ids or part names")
    names = tuple(dict.fromkeys(raw.tolist()))          # first-seen order
    lookup = {name: k for k, name in enumerate(names)}
    return np.array([lookup[s] for s in raw], dtype=np.int32), names


def import_mesh(
    path: str | Path,
    *,
    scale: float = 1.0,
    parts: Mapping[str, str | Path] | None = None,
    face_labels: str | Path | None = None,
    name: str | None = None,
    category: str = "user",
    up_axis: str = "z",
    part_names: Sequence[str] | None = None,
    mass: float | None = None,
    friction: float = 0.8,
    max_part_distance: float = 0.002,
    repair: bool = True,
) -> ObjectModel:
    """Load OBJ/STL/GLB/GLTF/PLY/OFF ``path`` as an object (see the module docstring).

    ``parts`` maps part names to part mesh files; ``face_labels`` is a .npy or .txt file of
    one int id or part name per triangle (``part_names`` names int ids). Not both.
    With ``repair``, an open mesh made of pieces is capped and unioned into a watertight one
    where that works (labels carried over); otherwise it is kept as is, with a note in meta.
    """
    path = Path(path)
    if parts and face_labels is not None:
        raise InvalidInputError("give part meshes or a face label file, not both", hint="drop one of them")
    if not (np.isfinite(scale) and scale > 0):
        raise InvalidInputError(f"scale must be a positive number, got {scale}", hint="e.g. 0.001 for a mesh in mm")
    rotation = up_rotation(up_axis)
    mesh = read_mesh(path)
    transform = np.eye(4)
    transform[:3, :3] = rotation * scale
    mesh.apply_transform(transform)
    _check_size(float(mesh.extents.max()), scale, path)
    transform[:3, 3] = to_object_frame(mesh)

    if face_labels is not None:
        face_part, names = _read_face_labels(Path(face_labels), len(mesh.faces), part_names)
    elif parts:
        part_meshes = []
        for part_name, part_path in parts.items():
            part = read_mesh(part_path, what=f"part {part_name!r}")
            part.apply_transform(transform)
            part_meshes.append(part)
        nearest, distance = label_faces_by_nearest(mesh, part_meshes)
        names = tuple(parts)
        far = distance > max_part_distance
        if far.any():
            rest = "rest" if "body" in names else "body"
            nearest = np.where(far, len(names), nearest)
            names = names + (rest,)
        face_part = nearest.astype(np.int32)
        used = np.bincount(face_part, minlength=len(names))
        if (used[:len(parts)] == 0).any():
            missing = [n for n, c in zip(parts, used) if c == 0]
            raise InvalidInputError(f"part meshes {missing} are not near any face of {path.name}",
                                    hint="part meshes must be in the same units and frame as the main mesh")
    else:
        face_part, names = np.zeros(len(mesh.faces), dtype=np.int32), ("body",)

    meta = {"display_name": category, "file": str(path.resolve()), "scale": float(scale), "up": up_axis}
    if repair and not mesh.is_watertight:
        repaired = close_and_union(mesh, face_part)
        if repaired is not None:
            mesh, face_part = repaired.mesh, repaired.face_part
            to_object_frame(mesh)                        # unchanged unless a dropped sheet was lowest
            meta["repair"] = (f"capped {repaired.capped_holes} holes, dropped {repaired.dropped_sheets} flat sheets, "
                              f"unioned into {repaired.pieces} solid(s)")
    watertight = bool(mesh.is_watertight)
    meta["watertight"] = watertight
    if mass is None:
        mass = float(mesh.volume * DEFAULT_DENSITY) if watertight and mesh.volume > 0 else DEFAULT_MASS
    if not watertight:
        meta["note"] = ("mesh is not watertight: volume, mass and inside tests are approximate; "
                        "collision uses its convex decomposition")
    return ObjectModel(
        name=name or path.stem, category=category, mesh=mesh, face_part=face_part, part_names=tuple(names),
        mass=mass, friction=friction, split="user", source=f"file:{path.name}", meta=meta,
    )
