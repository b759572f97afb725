"""Partial single-view clouds paired with an instance's grasp labels, rendered on demand and cached.

Clouds are cheap to re-render and deterministic, so they are not part of the committed
dataset: ``render_view(grasps, view_seed)`` puts the object on the table centre at a seeded
yaw, renders it from a random camera on perception's view cap (observe with
``random_view``), back-projects and farthest-point-samples 4096 points, and moves the
object-frame grasps into that cloud's world frame:

    grasp_world = cloud_transform @ object_pose @ grasp_object

A ``ViewCache`` keeps each rendered cloud under ``cache_dir()/views/<dataset version>/``,
keyed by the instance, the view seed and the render settings, so training can draw several
views per instance without re-rendering. The online augmentations (rotation, dropout,
cropping, noise) are applied later, per sample, by the reader.
"""

from __future__ import annotations

import hashlib
import json
import math
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ovgrasp_studio.atomic import load_npz, save_npz
from ovgrasp_studio.datagen.config import DATASET_VERSION
from ovgrasp_studio.datagen.dataset import InstanceGrasps
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.paths import cache_dir

N_POINTS = 4096


@dataclass(frozen=True)
class RenderSettings:
    """How a view is rendered (part of the cache key)."""

    n_points: int = N_POINTS
    image_size: tuple[int, int] = (640, 480)
    distance: tuple[float, float] = (0.35, 0.65)                        # m, camera to target
    elevation: tuple[float, float] = (math.radians(25), math.radians(70))
    target_jitter: float = 0.02                                         # m

    def digest(self) -> str:
        text = json.dumps({k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]


@dataclass(frozen=True, eq=False)
class GraspView:
    """One rendered view of an instance and its grasps in the view's world frame."""

    name: str
    view_seed: int
    cloud: np.ndarray            # (n_points, 3) float32, world frame (table top z = 0)
    object_pose: np.ndarray      # (4, 4) float64 object -> world
    cloud_transform: np.ndarray  # (4, 4) float64 world -> cloud frame (identity: no rotation at render time)
    grasps: np.ndarray           # (M, 4, 4) float32 world-frame hand poses, rows as in the instance file
    labels: np.ndarray           # (M,) uint8


def view_seed(name: str, view: int, seed: int = 0) -> int:
    """The render seed of view number ``view`` of instance ``name`` (a stable 31-bit integer)."""
    return int(np.random.SeedSequence([int(seed), zlib.crc32(name.encode()), int(view)]).generate_state(1)[0] >> 1)


def grasps_to_world(poses_object: np.ndarray, object_pose: np.ndarray, cloud_transform: np.ndarray) -> np.ndarray:
    """(M, 4, 4) float32: object-frame grasps moved by the object pose and the cloud transform."""
    T = np.asarray(cloud_transform, np.float64) @ np.asarray(object_pose, np.float64)
    return (T[None] @ np.asarray(poses_object, np.float64)).astype(np.float32)


def render_cloud(name: str, seed: int, settings: RenderSettings = RenderSettings(),
                 mesh_hash: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cloud (N, 3) float32, object_pose, cloud_transform) of the library object ``name``.

    With ``mesh_hash`` (the one the labels were made on), a library mesh that has since
    changed is refused: its cloud would not match the grasps.
    """
    from ovgrasp_studio.objects.library import load_object
    from ovgrasp_studio.perception.augment import AugmentConfig
    from ovgrasp_studio.perception.camera import ViewRange
    from ovgrasp_studio.perception.observe import observe
    from ovgrasp_studio.perception.scene import upright_pose

    obj = load_object(name)
    if mesh_hash is not None and obj.mesh_hash != mesh_hash:
        raise InvalidInputError(f"the grasp labels of {name} were made on another version of its mesh",
                                hint="regenerate them with `ovgrasp-studio datagen --regenerate-stale`")
    rng = np.random.default_rng(seed)
    object_pose = upright_pose(0.0, 0.0, float(rng.uniform(0.0, 2 * math.pi)))
    augment = AugmentConfig(random_view=True, view_range=ViewRange(distance=settings.distance, elevation=settings.elevation,
                                                                   target_jitter=settings.target_jitter),
                            rotate_z=False, max_tilt=0.0, dropout=0.0, crop_probability=0.0, noise_std=0.0)
    obs = observe(obj, poses=[object_pose], seed=int(seed), n_points=settings.n_points,
                  image_size=settings.image_size, augment=augment, shadows=False, allow_repeats=True)
    return obs.cloud.points.astype(np.float32), obs.object_poses[0], obs.cloud_transform


def _to_view(grasps: InstanceGrasps, seed: int, cloud, object_pose, cloud_transform) -> GraspView:
    return GraspView(name=grasps.name, view_seed=int(seed), cloud=cloud, object_pose=np.asarray(object_pose, np.float64),
                     cloud_transform=np.asarray(cloud_transform, np.float64),
                     grasps=grasps_to_world(grasps.poses, object_pose, cloud_transform), labels=grasps.label.copy())


def render_view(grasps: InstanceGrasps, seed: int, settings: RenderSettings = RenderSettings()) -> GraspView:
    """Render one partial view of the instance and pair it with its grasps (no cache)."""
    return _to_view(grasps, seed, *render_cloud(grasps.name, seed, settings, grasps.record.get("mesh_hash")))


class ViewCache:
    """Rendered clouds on disk: ``<root>/<settings digest>/<category>/<NNN>/<seed>.npz``.

    A cached file records the mesh hash it was rendered from; a file for another mesh (the
    object library changed) is re-rendered rather than trusted.
    """

    def __init__(self, root=None, settings: RenderSettings = RenderSettings()):
        self.root = Path(root) if root is not None else cache_dir() / "views" / DATASET_VERSION
        self.settings = settings

    def path(self, name: str, seed: int) -> Path:
        category, _, index = name.partition("/")
        if not index or ".." in name or "/" in index:
            raise InvalidInputError(f"instance name {name!r} is not of the form category/NNN")
        return self.root / self.settings.digest() / category / index / f"{int(seed)}.npz"

    def cloud(self, name: str, seed: int, mesh_hash: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        path = self.path(name, seed)
        if path.exists():
            try:
                arrays = load_npz(path)
                if str(arrays["mesh_hash"]) == mesh_hash:
                    return arrays["cloud"], arrays["object_pose"], arrays["cloud_transform"]
            except (OSError, ValueError, KeyError):
                pass   # damaged or foreign file: render again
        cloud, object_pose, cloud_transform = render_cloud(name, seed, self.settings, mesh_hash)
        save_npz(path, cloud=cloud, object_pose=object_pose, cloud_transform=cloud_transform, mesh_hash=np.array(mesh_hash))
        return cloud, object_pose, cloud_transform

    def view(self, grasps: InstanceGrasps, seed: int) -> GraspView:
        return _to_view(grasps, seed, *self.cloud(grasps.name, seed, grasps.record["mesh_hash"]))


def _render_task(task: tuple[str, int, str, str, RenderSettings, bool]) -> bool:
    name, seed, mesh_hash, root, settings, skip_stale = task
    cache = ViewCache(root, settings)
    existed = cache.path(name, seed).exists()
    try:
        cache.cloud(name, seed, mesh_hash)
    except InvalidInputError:
        if not skip_stale:
            raise
        return False   # the library mesh changed since labelling: no file, the caller sees it missing
    return not existed


def prerender(tasks: list[tuple[str, int, str]], cache: ViewCache | None = None, workers: int | None = None,
              progress: bool = True, skip_stale: bool = False) -> int:
    """Render (name, view seed, mesh hash) views missing from the cache on ``workers`` processes;
    returns how many were rendered. Workers are spawned, not forked (a renderer forked from a
    process that has rendered hangs on its EGL context), so a calling script needs the usual
    ``if __name__ == "__main__":`` guard. ``skip_stale`` leaves out views whose library mesh no
    longer matches the labels instead of failing (their cache files stay absent)."""
    import multiprocessing as mp
    import os

    from ovgrasp_studio.progress import bar as progress_bar

    cache = cache or ViewCache()
    # files already there are left to the loader's mesh-hash check: spawning workers costs seconds
    jobs = [(n, int(s), h, str(cache.root), cache.settings, bool(skip_stale)) for n, s, h in tasks
            if not cache.path(n, s).exists()]
    if not jobs:
        return 0
    workers = max(1, min(len(os.sched_getaffinity(0)) if workers is None else int(workers), len(jobs)))
    bar = progress_bar(len(jobs), "rendering views", unit="view", enabled=progress)   # drawn on a terminal only
    rendered = 0
    try:
        if workers == 1:
            results = map(_render_task, jobs)
            for new in results:
                rendered += int(new)
                bar.update(1)
        else:
            with mp.get_context("spawn").Pool(workers) as pool:
                for new in pool.imap_unordered(_render_task, jobs):
                    rendered += int(new)
                    bar.update(1)
    finally:
        bar.close()
    return rendered
