"""A table-top scene for rendering: a table, a floor, a sky and objects at given poses.

World frame: metres, +z up, the table top is the plane z = TABLE_TOP_Z = 0 and the table
is centred on the origin. Each object is a static body (this scene is for rendering only;
simulation builds its own with collision hulls) whose frame is the ObjectModel's frame,
so an object resting upright on the table has pose translation z = 0.

Each part of an object is its own visual geom, so the segmentation render gives (object,
part) ground truth per pixel with no nearest-face search. What the camera sees carries no
part label: each instance's materials come from perception/materials.py (the old per-part
tints remain only as the ``oracle_tints`` debugging appearance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from ovgrasp_studio.perception import gl  # noqa: F401  (sets MUJOCO_GL before mujoco loads)

import mujoco
import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.perception.camera import rotation_to_quat
from ovgrasp_studio.perception.materials import APPEARANCES, Material, material_plan

TABLE_TOP_Z = 0.0
BACKGROUND_ID = -1   # segmentation id of sky, floor and anything that is neither object nor table
TABLE_ID = -2        # segmentation id of the table

# Distinct, not-too-saturated object colours (RGBA); object k takes entry k mod len.
# Blue first: it stands out best against the wooden table.
PALETTE = (
    (0.20, 0.50, 0.80, 1.0), (0.85, 0.33, 0.24, 1.0), (0.30, 0.65, 0.35, 1.0), (0.93, 0.70, 0.20, 1.0),
    (0.55, 0.35, 0.70, 1.0), (0.15, 0.65, 0.65, 1.0), (0.80, 0.45, 0.60, 1.0), (0.50, 0.50, 0.50, 1.0),
)


@dataclass(frozen=True)
class TableSpec:
    size: tuple[float, float] = (1.2, 0.8)   # table top x, y extent (m)
    thickness: float = 0.03
    height: float = 0.74                      # floor to table top (m)
    rgba: tuple[float, float, float, float] = (0.62, 0.46, 0.32, 1.0)

    def __post_init__(self):
        if min(self.size) <= 0 or self.thickness <= 0 or self.height <= self.thickness:
            raise InvalidInputError(f"table dimensions must be positive (height > thickness), got {self}")


@dataclass(frozen=True, eq=False)
class TableScene:
    model: mujoco.MjModel
    objects: tuple[ObjectModel, ...]
    poses: np.ndarray            # (K, 4, 4) float64 object-to-world
    geom_object: np.ndarray      # (ngeom,) int32: object index, TABLE_ID or BACKGROUND_ID
    geom_part: np.ndarray        # (ngeom,) int32: part index of that object, -1 for non-objects
    camera_id: int               # the one camera render.py moves to each requested view
    table: TableSpec

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objects)


def _check_poses(poses, n: int) -> np.ndarray:
    P = np.asarray(poses, dtype=np.float64)
    if P.shape != (n, 4, 4):
        raise InvalidInputError(f"expected {n} object poses of shape (4, 4), got array of shape {P.shape}",
                                hint="pass one 4x4 object-to-world matrix per object, or use place_on_table")
    for i, T in enumerate(P):
        R = T[:3, :3]
        if not np.isfinite(T).all() or not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
            raise InvalidInputError(f"pose of object {i} is not a finite rigid transform",
                                    hint="its 3x3 block must be a rotation (orthonormal, det 1)")
    return P


def part_colors(rgba, n_parts: int) -> np.ndarray:
    """(n_parts, 4) tints of one object colour: part 0 as given, later parts alternately lighter/darker."""
    base = np.asarray(rgba, dtype=np.float64)
    out = np.tile(base, (n_parts, 1))
    for p in range(1, n_parts):
        t = min(0.6, 0.3 * math.ceil(p / 2))
        out[p, :3] = base[:3] + (1 - base[:3]) * t if p % 2 else base[:3] * (1 - t)
    return out


def _object_rgba(obj: ObjectModel, k: int, rgba) -> tuple[float, ...]:
    if rgba is not None:
        value = rgba[k]
    else:
        value = obj.meta.get("rgba", PALETTE[k % len(PALETTE)])
    value = tuple(float(v) for v in value)
    if len(value) == 3:
        value = value + (1.0,)
    if len(value) != 4 or not all(0.0 <= v <= 1.0 for v in value):
        raise InvalidInputError(f"colour of object {k} must be RGBA in [0, 1], got {value}")
    return value


def _part_materials(obj: ObjectModel, k: int, rgba, appearance: str) -> list[Material]:
    """What each part of object ``k`` looks like: its material plan, or (oracle) part-coded tints."""
    if appearance == "materials" and rgba is None and "rgba" not in obj.meta:
        # a training set may redraw an instance's look: meta["material_salt"] (scorer/data.py)
        return material_plan(obj.name, len(obj.part_names), salt=int(obj.meta.get("material_salt", 0)))
    colors = part_colors(_object_rgba(obj, k, rgba), len(obj.part_names))
    if appearance == "materials":              # a given colour: the whole object in it, no part tints
        colors[:] = colors[0]
    return [Material("oracle_tint" if appearance == "oracle_tints" else "given", tuple(float(c) for c in colors[p]),
                     specular=0.3, shininess=0.3) for p in range(len(obj.part_names))]


def _add_part_meshes(spec: mujoco.MjSpec, body, obj: ObjectModel, k: int, materials: list[Material]) -> list[int]:
    """One visual mesh geom per non-empty part; returns the part index of each geom added."""
    parts = []
    for p in range(len(obj.part_names)):
        faces = np.flatnonzero(obj.face_part == p)
        if faces.size == 0:
            continue
        sub = obj.mesh.submesh([faces], append=True)
        verts = np.asarray(sub.vertices, dtype=np.float64)
        if len(verts) < 4:  # MuJoCo wants 4 vertices per mesh; an unused duplicate is harmless
            verts = np.vstack([verts, np.repeat(verts[:1], 4 - len(verts), axis=0)])
        mesh = spec.add_mesh(name=f"obj{k}_part{p}")
        mesh.uservert = verts.ravel().tolist()
        mesh.userface = np.asarray(sub.faces, dtype=np.int64).ravel().tolist()
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # open or flat part meshes have no volume
        m = materials[p]
        spec.add_material(name=f"obj{k}_part{p}", rgba=list(m.rgba), specular=m.specular, shininess=m.shininess,
                          reflectance=m.reflectance)
        body.add_geom(name=f"obj{k}_part{p}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh.name,
                      material=f"obj{k}_part{p}", rgba=list(m.rgba), contype=0, conaffinity=0, group=1)
        parts.append(p)
    return parts


def build_scene(objects: Sequence[ObjectModel] | ObjectModel, poses, *, table: TableSpec = TableSpec(),
                rgba: Sequence[Sequence[float]] | None = None, appearance: str = "materials",
                max_image_size: tuple[int, int] = (640, 480)) -> TableScene:
    """Compile a MuJoCo scene of ``objects`` at ``poses`` (one 4x4 object-to-world matrix each).

    ``appearance``: "materials" (default) draws each instance's materials from a realistic
    palette, seeded by its name (perception/materials.py); ``rgba`` (or ``obj.meta['rgba']``)
    paints a whole object one given colour instead. "oracle_tints" shades each part of the
    object's colour differently: a debugging oracle, the image then shows the part labels.
    """
    if appearance not in APPEARANCES:
        raise InvalidInputError(f"unknown appearance {appearance!r}", hint=f"choose one of {', '.join(APPEARANCES)}")
    objects = (objects,) if isinstance(objects, ObjectModel) else tuple(objects)
    if not objects:
        raise InvalidInputError("a scene needs at least one object")
    for o in objects:
        if not isinstance(o, ObjectModel):
            raise InvalidInputError(f"scene objects must be ObjectModel, got {type(o).__name__}",
                                    hint="load one with ovgrasp_studio.objects.library.load_object(name)")
    if rgba is not None and len(rgba) != len(objects):
        raise InvalidInputError(f"got {len(rgba)} colours for {len(objects)} objects")
    P = _check_poses(poses, len(objects))

    spec = mujoco.MjSpec()
    spec.modelname = "ovgrasp_table_scene"
    spec.stat.extent = 2.0                      # near plane 0.02 m, far plane 100 m
    spec.stat.center = [0.0, 0.0, 0.0]
    vis = spec.visual
    vis.global_.offwidth, vis.global_.offheight = int(max_image_size[0]), int(max_image_size[1])
    vis.quality.offsamples = 0                  # no MSAA: segmentation ids must not blend at edges
    vis.headlight.ambient = [0.35, 0.35, 0.35]
    vis.headlight.diffuse = [0.35, 0.35, 0.35]
    vis.headlight.specular = [0.05, 0.05, 0.05]
    vis.map.znear = 0.01

    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.78, 0.84, 0.92], rgb2=[0.35, 0.40, 0.48], width=256, height=256)
    spec.add_texture(name="floor", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.42, 0.42, 0.44], rgb2=[0.36, 0.36, 0.38], width=256, height=256)
    floor_mat = spec.add_material(name="floor", texrepeat=[24, 24], reflectance=0.0)
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor"
    spec.add_material(name="table", specular=0.2, shininess=0.3)

    world = spec.worldbody
    labels: dict[str, tuple[int, int]] = {}  # geom name -> (segmentation id, part id)

    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.1],
                   pos=[0, 0, TABLE_TOP_Z - table.height], material="floor")
    hx, hy = 0.5 * table.size[0], 0.5 * table.size[1]
    world.add_geom(name="table_top", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, 0.5 * table.thickness],
                   pos=[0, 0, TABLE_TOP_Z - 0.5 * table.thickness], rgba=list(table.rgba), material="table")
    labels["table_top"] = (TABLE_ID, -1)
    leg_h = 0.5 * (table.height - table.thickness)
    for i, (sx, sy) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)]):
        world.add_geom(name=f"table_leg{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.025, 0.025, leg_h],
                       pos=[sx * (hx - 0.05), sy * (hy - 0.05), TABLE_TOP_Z - table.thickness - leg_h],
                       rgba=[0.45, 0.33, 0.23, 1.0], material="table")
        labels[f"table_leg{i}"] = (TABLE_ID, -1)

    for k, (obj, T) in enumerate(zip(objects, P)):
        body = world.add_body(name=f"obj{k}", pos=T[:3, 3].tolist(), quat=rotation_to_quat(T[:3, :3]).tolist())
        for p in _add_part_meshes(spec, body, obj, k, _part_materials(obj, k, rgba, appearance)):
            labels[f"obj{k}_part{p}"] = (k, p)

    world.add_light(name="key", pos=[0.6, -0.8, 1.6], dir=[-0.35, 0.5, -0.8], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                    diffuse=[0.55, 0.55, 0.52], specular=[0.15, 0.15, 0.15], castshadow=True)
    camera = world.add_camera(name="observer", pos=[0, -0.6, 0.6])
    camera.sensor_size = [1.0, 1.0]  # intrinsics mode; render.py writes the real values per view

    try:
        model = spec.compile()
    except Exception as e:  # MuJoCo reports malformed meshes as plain ValueErrors
        raise InvalidInputError(f"MuJoCo could not compile the scene: {e}",
                                hint="check the object meshes (finite vertices, valid faces)") from None
    # Look geoms up by name: the compiler, not the order of add_geom calls, decides geom ids.
    geom_object = np.full(model.ngeom, BACKGROUND_ID, dtype=np.int32)
    geom_part = np.full(model.ngeom, -1, dtype=np.int32)
    for g in range(model.ngeom):
        geom_object[g], geom_part[g] = labels.get(model.geom(g).name, (BACKGROUND_ID, -1))
    return TableScene(model=model, objects=objects, poses=P, geom_object=geom_object, geom_part=geom_part,
                      camera_id=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "observer"), table=table)


# --- resting objects on the table ------------------------------------------------------------

def footprint_radius(obj: ObjectModel) -> float:
    """Radius of the circle about the object-frame z axis that holds the whole mesh (m)."""
    return float(np.linalg.norm(np.asarray(obj.mesh.vertices)[:, :2], axis=1).max())


def upright_pose(x: float, y: float, yaw: float) -> np.ndarray:
    """Object frame resting on the table top at (x, y), turned by ``yaw`` about +z."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = [x, y, TABLE_TOP_Z]
    return T


def place_on_table(objects: Sequence[ObjectModel] | ObjectModel, seed: int | np.random.Generator = 0, *, table: TableSpec = TableSpec(),
                   spread: float = 0.25, gap: float = 0.01, edge_margin: float = 0.03,
                   tries: int = 500) -> list[np.ndarray]:
    """Upright poses with seeded yaw and xy positions whose footprints stay ``gap`` apart.

    Positions are drawn uniformly in a square of half-side ``spread`` about the table
    centre (widened to the table when the objects need it), by rejection sampling.
    """
    objects = (objects,) if isinstance(objects, ObjectModel) else tuple(objects)
    if not objects:
        raise InvalidInputError("place_on_table needs at least one object")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    radii = np.array([footprint_radius(o) for o in objects])
    hx, hy = 0.5 * table.size[0] - edge_margin, 0.5 * table.size[1] - edge_margin
    if (radii > min(hx, hy)).any():
        i = int(np.argmax(radii))
        raise InvalidInputError(f"object {objects[i].name!r} ({2 * radii[i]:.2f} m across) does not fit on the table",
                                hint="use a larger TableSpec(size=...) or a smaller object")
    needed = math.sqrt(np.sum((2 * radii + gap) ** 2))  # side of a square holding all footprints
    half = max(spread, 0.5 * needed)
    yaws = rng.uniform(0.0, 2 * math.pi, len(objects))
    order = np.argsort(-radii, kind="stable")  # big ones first: they are the hardest to fit
    for _ in range(20):
        placed: dict[int, np.ndarray] = {}
        for i in order:
            lim = np.minimum([half, half], [hx, hy]) - radii[i]
            lim = np.maximum(lim, 0.0)
            for _ in range(tries):
                xy = rng.uniform(-lim, lim)
                if all(np.linalg.norm(xy - placed[j]) >= radii[i] + radii[j] + gap for j in placed):
                    placed[i] = xy
                    break
            else:
                break
        if len(placed) == len(objects):
            return [upright_pose(placed[i][0], placed[i][1], yaws[i]) for i in range(len(objects))]
        half = min(half * 1.25, max(hx, hy))
    raise InvalidInputError(f"could not place {len(objects)} objects on the table without overlap",
                            hint="use fewer or smaller objects, a larger table, or pass poses explicitly")
