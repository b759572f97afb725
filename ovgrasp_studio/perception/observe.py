"""The one entry point: objects on a table -> an RGB-D observation and its partial cloud.

``observe`` is a pure function of its inputs and ``seed``: the same call gives the same
arrays. The seed is split into independent streams for placement, view, augmentation
and sampling, so turning one of them on does not change the others.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from ovgrasp_studio.atomic import load_npz, save_npz, write_json
from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.perception.augment import AugmentConfig, augment_cloud
from ovgrasp_studio.perception.backproject import backproject
from ovgrasp_studio.perception.camera import Camera, Intrinsics, framing_view, random_view
from ovgrasp_studio.perception.cloud import PointCloud
from ovgrasp_studio.perception.depth_noise import DepthNoise, apply_depth_noise
from ovgrasp_studio.perception.downsample import DEFAULT_N_POINTS, farthest_point_sample
from ovgrasp_studio.perception.outliers import remove_outliers
from ovgrasp_studio.perception.render import SceneRenderer
from ovgrasp_studio.perception.scene import build_scene, place_on_table

SCHEMA_VERSION = 1
MAX_RANGE_M = 1.5        # the working volume of a scene cloud: a structured-light sensor's useful range
IMAGE_ARRAYS = ("rgb", "depth", "segmentation", "part_segmentation")


@dataclass(frozen=True, eq=False)
class Observation:
    rgb: np.ndarray                 # (H, W, 3) uint8
    depth: np.ndarray               # (H, W) float32 metres along the optical axis, 0 = no return
    segmentation: np.ndarray        # (H, W) int32 object index; -1 background, -2 table
    part_segmentation: np.ndarray   # (H, W) int32 part index on object pixels, -1 elsewhere (ground truth)
    camera: Camera
    cloud: PointCloud               # downsampled; in the world frame moved by cloud_transform
    object_names: tuple[str, ...]
    object_poses: np.ndarray        # (K, 4, 4) float64 object-to-world
    cloud_transform: np.ndarray     # (4, 4) rigid map world -> cloud frame (identity without rotation augment)
    seed: int = 0

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Every array, flat, for one .npz (the cloud's fields are prefixed ``cloud_``)."""
        out = {name: getattr(self, name) for name in IMAGE_ARRAYS}
        out["object_poses"] = self.object_poses
        out["cloud_transform"] = self.cloud_transform
        out.update({f"cloud_{k}": v for k, v in self.cloud.to_arrays().items()})
        return out

    def to_record(self) -> dict:
        """The small JSON-able part: camera, names, seed."""
        return {"schema_version": SCHEMA_VERSION, "camera": self.camera.to_dict(),
                "object_names": list(self.object_names), "seed": int(self.seed), "n_points": len(self.cloud)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], record: dict) -> "Observation":
        missing = [k for k in (*IMAGE_ARRAYS, "object_poses", "cloud_transform", "cloud_points") if k not in arrays]
        if missing:
            raise InvalidInputError(f"observation arrays lack {', '.join(missing)}",
                                    hint="save observations with Observation.save or to_arrays()")
        if record.get("schema_version") != SCHEMA_VERSION:
            raise InvalidInputError(f"observation schema version {record.get('schema_version')!r} is not "
                                    f"{SCHEMA_VERSION}", hint="re-create the observation with this version")
        cloud = PointCloud.from_arrays({k[6:]: v for k, v in arrays.items() if k.startswith("cloud_")
                                        and k != "cloud_transform"}, min_points=1)
        return cls(rgb=arrays["rgb"], depth=arrays["depth"], segmentation=arrays["segmentation"],
                   part_segmentation=arrays["part_segmentation"], camera=Camera.from_dict(record["camera"]),
                   cloud=cloud, object_names=tuple(record["object_names"]),
                   object_poses=np.asarray(arrays["object_poses"], dtype=np.float64),
                   cloud_transform=np.asarray(arrays["cloud_transform"], dtype=np.float64),
                   seed=int(record.get("seed", 0)))

    def save(self, directory: str | os.PathLike) -> None:
        """``observation.npz`` + ``observation.json`` in ``directory`` (atomic writes)."""
        directory = Path(directory)
        save_npz(directory / "observation.npz", **self.to_arrays())
        write_json(directory / "observation.json", self.to_record())

    @classmethod
    def load(cls, directory: str | os.PathLike) -> "Observation":
        import json

        directory = Path(directory)
        npz, meta = directory / "observation.npz", directory / "observation.json"
        if not npz.exists() or not meta.exists():
            raise NotFoundError(f"no saved observation in {directory}", hint="save one with Observation.save")
        return cls.from_arrays(load_npz(npz), json.loads(meta.read_text()))


def _resolve_objects(objects) -> tuple[ObjectModel, ...]:
    items = [objects] if isinstance(objects, (ObjectModel, str)) else list(objects)
    if not items:
        raise InvalidInputError("observe needs at least one object")
    out = []
    for item in items:
        if isinstance(item, str):
            try:
                from ovgrasp_studio.objects.library import load_object
            except ImportError:
                raise NotFoundError(f"cannot load object {item!r}: the object library is not available",
                                    hint="pass an ObjectModel instead") from None
            item = load_object(item)
        if not isinstance(item, ObjectModel):
            raise InvalidInputError(f"observe takes ObjectModels or library names, got {type(item).__name__}")
        out.append(item)
    return tuple(out)


def world_corners(objects: Sequence[ObjectModel], poses: np.ndarray) -> np.ndarray:
    """(8K, 3) corners of every object's bounding box, in the world."""
    corners = []
    for obj, T in zip(objects, poses):
        lo, hi = np.asarray(obj.mesh.bounds, dtype=np.float64)
        box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        corners.append(box @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(corners)


def observe(objects, poses=None, *, camera: Camera | None = None, seed: int = 0,
            n_points: int | None = DEFAULT_N_POINTS, image_size: tuple[int, int] | None = None,
            augment: AugmentConfig | None = None, keep_table: bool = False, shadows: bool = True,
            allow_repeats: bool = False, appearance: str = "materials",
            depth_noise: DepthNoise | None = None, scene_cloud: bool = False,
            max_range_m: float = MAX_RANGE_M) -> Observation:
    """Render ``objects`` on a table and back-project the visible surface.

    ``appearance``: label-free materials (default) or the ``oracle_tints`` debugging option
    (scene.build_scene). ``depth_noise``: the sensor model of perception/depth_noise.py (the
    pipeline passes ``SENSOR`` unless --clean-depth); None keeps the renderer's exact depth.

    ``poses`` default to ``place_on_table`` with this seed; ``camera`` defaults to a
    front-above view framing all objects (``framing_view``; a random view on the cap
    when ``augment.random_view``). The cloud
    holds object points only (plus the table with ``keep_table``), downsampled by
    farthest-point sampling to ``n_points`` (None keeps all).

    ``scene_cloud``: the cloud holds whatever the camera sees within ``max_range_m`` of it
    (table, objects, anything else), as a sensor gives it, with the ground-truth object id per
    point (TABLE_ID on the table, BACKGROUND_ID elsewhere) for the judge only; the method
    segments it (perception/segment_scene.py).
    """
    objects = _resolve_objects(objects)
    # spawn(5)[:4] == spawn(4): the noise stream was added without moving the others
    place_ss, view_ss, augment_ss, sample_ss, noise_ss = np.random.SeedSequence(seed).spawn(5)
    if poses is None:
        poses = place_on_table(objects, np.random.default_rng(place_ss))
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim == 2:  # one object, one 4x4 pose
        poses = poses[None]
    if poses.shape != (len(objects), 4, 4):
        raise InvalidInputError(f"expected {len(objects)} poses of shape (4, 4), got array of shape {poses.shape}",
                                hint="pass one object-to-world matrix per object, or poses=None to place them")
    if camera is None:
        width, height = image_size or (640, 480)
        intrinsics = Intrinsics.from_fov(width=width, height=height)
        corners = world_corners(objects, poses)
        if augment is not None and augment.random_view:
            centre = 0.5 * (corners.min(axis=0) + corners.max(axis=0))
            camera = random_view(np.random.default_rng(view_ss), centre, view_range=augment.view_range,
                                 intrinsics=intrinsics)
        else:
            camera = framing_view(corners, intrinsics=intrinsics)
    elif image_size is not None and tuple(image_size) != camera.intrinsics.size:
        raise InvalidInputError(f"image_size {tuple(image_size)} differs from the camera's {camera.intrinsics.size}",
                                hint="leave image_size out when passing a camera")

    scene = build_scene(objects, poses, max_image_size=camera.intrinsics.size, appearance=appearance)
    with SceneRenderer(scene, camera.intrinsics.size, shadows=shadows) as renderer:
        frame = renderer.render(camera)
    if depth_noise is not None:
        K = camera.intrinsics
        frame = replace(frame, depth=apply_depth_noise(frame.depth, K.fx, K.fy, K.cx, K.cy,
                                                       np.random.default_rng(noise_ss), depth_noise))
    cloud = backproject(frame, keep_table=keep_table, min_points=1, scene=scene_cloud,
                        max_range_m=max_range_m if scene_cloud else None)
    if depth_noise is not None:
        cloud = remove_outliers(cloud)          # the sensor's flying pixels, before FPS picks them first
    transform = np.eye(4)
    if augment is not None:
        cloud, transform = augment_cloud(cloud, augment, np.random.default_rng(augment_ss))
    if n_points is not None:
        cloud = farthest_point_sample(cloud, n_points, rng=np.random.default_rng(sample_ss),
                                      allow_repeats=allow_repeats)
    return Observation(rgb=frame.rgb, depth=frame.depth, segmentation=frame.segmentation,
                       part_segmentation=frame.part_segmentation, camera=camera, cloud=cloud,
                       object_names=scene.object_names, object_poses=scene.poses, cloud_transform=transform,
                       seed=int(seed))
