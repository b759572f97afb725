"""Depth image -> partial, coloured point cloud in the world frame.

A pixel (u, v) with depth z (along the optical axis) lies at
x_cam = ((u - cx) z / fx, (v - cy) z / fy, z) in the OpenCV camera frame, then at
pose @ x_cam in the world. Ground truth (object and part per point) comes from the
segmentation render of the same frame, so it is exact pixel for pixel.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.camera import Camera
from ovgrasp_studio.perception.cloud import DEFAULT_MIN_POINTS, PointCloud
from ovgrasp_studio.perception.render import RenderedFrame
from ovgrasp_studio.perception.scene import TABLE_ID


def depth_to_points(depth: np.ndarray, camera: Camera, mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World points (M, 3) float32 of the valid (depth > 0, finite, in ``mask``) pixels, and their flat pixel indices."""
    depth = np.asarray(depth)
    K = camera.intrinsics
    if depth.shape != (K.height, K.width):
        raise InvalidInputError(f"depth image has shape {depth.shape}, camera expects ({K.height}, {K.width})",
                                hint="use the camera the depth image was taken with")
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != depth.shape:
            raise InvalidInputError(f"mask has shape {mask.shape}, expected {depth.shape}")
        valid &= mask
    flat = np.flatnonzero(valid)
    v, u = np.divmod(flat, K.width)
    z = depth.reshape(-1)[flat].astype(np.float64)
    cam = np.stack([(u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z], axis=1)
    R, t = camera.pose[:3, :3], camera.pose[:3, 3]
    return (cam @ R.T + t).astype(np.float32), flat


def backproject(frame: RenderedFrame, *, keep_table: bool = False, objects: list[int] | None = None,
                min_points: int = DEFAULT_MIN_POINTS, scene: bool = False,
                max_range_m: float | None = None) -> PointCloud:
    """The frame's visible surface as a PointCloud with ground-truth object and part ids.

    By default only object pixels are kept (the table is removed via segmentation);
    ``keep_table`` keeps table points too (object_id TABLE_ID, part_id -1), and
    ``objects`` restricts the cloud to those object indices. ``scene`` keeps every pixel
    with a return, as a sensor would (the segmentation then only labels the points, for the
    judge: objects by index, the table TABLE_ID, the rest BACKGROUND_ID); ``max_range_m``
    drops returns farther than that from the camera (the working volume).
    """
    seg = frame.segmentation
    if scene:
        keep = np.ones(seg.shape, bool)
    else:
        keep = seg >= 0 if objects is None else np.isin(seg, np.asarray(objects, dtype=np.int32))
        if keep_table:
            keep |= seg == TABLE_ID
    if max_range_m is not None:
        keep &= np.asarray(frame.depth) <= float(max_range_m)   # along the optical axis; the ray is longer
    points, flat = depth_to_points(frame.depth, frame.camera, keep)
    if max_range_m is not None and len(points):
        near = np.linalg.norm(points - frame.camera.pose[:3, 3].astype(np.float32), axis=1) <= float(max_range_m)
        points, flat = points[near], flat[near]
    if len(points) == 0:
        raise InvalidInputError(
            "no object is visible in this view: the back-projected cloud is empty",
            hint="aim the camera at the objects (camera.default_view) or move it closer",
        )
    return PointCloud(
        points=points,
        colors=frame.rgb.reshape(-1, 3)[flat],
        object_id=seg.reshape(-1)[flat],
        part_id=frame.part_segmentation.reshape(-1)[flat],
        min_points=min_points,
    )
