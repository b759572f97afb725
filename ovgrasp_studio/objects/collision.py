"""Convex collision pieces for physics: CoACD decomposition, cached on disk by mesh hash.

MuJoCo collides with each mesh geom's convex hull, so a mug given as one mesh loses its
handle hole and its inside. CoACD splits the surface into near-convex pieces; its default
concavity threshold (0.05) keeps a mug's handle hole open and its cavity empty (tested).
A decomposition takes seconds (~7-12 s for a procedural mug on 2 cores), so the result is
stored under ``cache_dir()/hulls/<mesh_hash>.npz`` and reused.
"""

from __future__ import annotations

import json
import logging

import numpy as np
import trimesh

from ovgrasp_studio.atomic import load_npz, save_npz
from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.objects.labeling import points_in_hulls  # noqa: F401  (re-exported for callers)
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.paths import cache_dir
from ovgrasp_studio.safepath import root_for

log = logging.getLogger(__name__)

# Part of the cache key: change any value and old cache files are recomputed.
COACD_PARAMS = {
    "threshold": 0.05,          # concavity; 0.03 also keeps the hole but gives ~40% more pieces
    "max_convex_hull": -1,
    "preprocess_mode": "auto",
    "resolution": 2000,
    "max_ch_vertex": 64,        # few vertices per hull keep MuJoCo's collision fast
    "seed": 0,                  # deterministic decompositions
}
MIN_HULL_VOLUME = 1e-9          # m^3 (1 mm^3): smaller pieces are numerical slivers
_CACHE_VERSION = 1


def cache_path(obj: ObjectModel):
    return cache_dir() / "hulls" / f"{obj.mesh_hash}.npz"


def is_solid_hull(vertices: np.ndarray, min_volume: float = MIN_HULL_VOLUME) -> bool:
    """True if the points span 3D (MuJoCo rejects flat or tiny meshes) with real volume."""
    v = np.asarray(vertices, dtype=np.float64)
    if len(v) < 4 or not np.isfinite(v).all():
        return False
    singular = np.linalg.svd(v - v.mean(axis=0), compute_uv=False)
    if singular[2] <= 1e-7 * max(singular[0], 1e-12):
        return False
    try:
        return float(trimesh.convex.convex_hull(v).volume) > min_volume
    except Exception:  # qhull fails on (near-)coplanar input
        return False


def _coacd(vertices: np.ndarray, faces: np.ndarray, params: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    import coacd

    coacd.set_log_level("error")
    mesh = coacd.Mesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int32))
    return [(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in coacd.run_coacd(mesh, **params)]


def _decompose(obj: ObjectModel, run=_coacd) -> list[tuple[np.ndarray, np.ndarray]]:
    """CoACD in a child process: on some meshes (flush-touching cut faces, sliver triangles) its
    "auto" preprocessing aborts the whole interpreter with no exception, which would silently kill
    a datagen or benchmark worker. A child that dies is retried once with preprocessing off (which
    worked on those meshes); a second death raises with the mesh named."""
    import concurrent.futures as cf
    import multiprocessing as mp

    v, f = np.asarray(obj.mesh.vertices), np.asarray(obj.mesh.faces)
    tries = [COACD_PARAMS, {**COACD_PARAMS, "preprocess_mode": "off"}]
    for attempt, params in enumerate(tries):
        with cf.ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as pool:
            try:
                return pool.submit(run, v, f, params).result()
            except cf.process.BrokenProcessPool:
                log.warning("CoACD died on %s (preprocess_mode=%s)%s", obj.name, params["preprocess_mode"],
                            "; retrying without preprocessing" if attempt + 1 < len(tries) else "")
    raise OvgraspError(f"the convex decomposition (CoACD) crashed on {obj.name}, also without preprocessing",
                       hint="repair the mesh (ovgrasp-studio import repairs a user mesh) or remove sliver faces")


def _to_hulls(pieces: list[tuple[np.ndarray, np.ndarray]]) -> list[trimesh.Trimesh]:
    hulls = []
    for vertices, _ in pieces:
        if is_solid_hull(vertices):
            hulls.append(trimesh.convex.convex_hull(vertices))
    return hulls


def _save(path, pieces: list[tuple[np.ndarray, np.ndarray]]) -> None:
    save_npz(
        path,
        root=root_for(path, cache_dir()),        # below the cache folder: never through a planted link
        vertices=np.concatenate([v for v, _ in pieces]) if pieces else np.zeros((0, 3)),
        faces=np.concatenate([f for _, f in pieces]) if pieces else np.zeros((0, 3), dtype=np.int64),
        vertex_counts=np.array([len(v) for v, _ in pieces], dtype=np.int64),
        face_counts=np.array([len(f) for _, f in pieces], dtype=np.int64),
        params=np.array(json.dumps({"version": _CACHE_VERSION, **COACD_PARAMS}, sort_keys=True)),
    )


def _load(path) -> list[tuple[np.ndarray, np.ndarray]] | None:
    try:
        data = load_npz(path)
        if str(data["params"]) != json.dumps({"version": _CACHE_VERSION, **COACD_PARAMS}, sort_keys=True):
            return None
        vs = np.split(data["vertices"], np.cumsum(data["vertex_counts"])[:-1])
        fs = np.split(data["faces"], np.cumsum(data["face_counts"])[:-1])
        return list(zip(vs, fs))
    except (OSError, KeyError, ValueError) as error:  # unreadable or foreign file: rebuild it
        log.warning("ignoring hull cache %s: %s", path, error)
        return None


def convex_parts(obj: ObjectModel, use_cache: bool = True) -> list[trimesh.Trimesh]:
    """Convex pieces of ``obj`` in its object frame, each a closed hull with >= 4
    non-coplanar vertices (what MuJoCo needs). The first call for a mesh runs CoACD;
    later calls read the cache."""
    path = cache_path(obj)
    pieces = _load(path) if use_cache and path.exists() else None
    if pieces is None:
        pieces = _decompose(obj)
        if use_cache:
            _save(path, pieces)
    hulls = _to_hulls(pieces)
    if not hulls:  # never leave physics without geometry: fall back to the whole hull
        hulls = [obj.mesh.convex_hull]
    return hulls
