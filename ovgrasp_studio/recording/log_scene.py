"""Static scene context: the observed cloud with its colours, the table, the camera image."""

from __future__ import annotations

import numpy as np
import rerun as rr

from ovgrasp_studio.recording.data import SessionData

TABLE_HALF = 0.15          # m: a table patch around the object, enough to read "up" and scale
TABLE_THICKNESS = 0.004


def point_radius(points: np.ndarray) -> float:
    """0.4 × the median nearest-neighbour spacing: the surface reads as a surface, yet points
    on top (P_target, C(g*)) do not swallow their neighbours."""
    from scipy.spatial import cKDTree

    if len(points) < 2:
        return 0.002
    dist, _ = cKDTree(points).query(points, k=2)
    return float(np.clip(0.4 * np.median(dist[:, 1]), 0.0005, 0.01))


def log_world_frame(rec: rr.RecordingStream) -> None:
    rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)


def log_cloud(rec: rr.RecordingStream, data: SessionData) -> None:
    if not data.ready("observe", "points.npy", "colors.npy", what="the point cloud"):
        return
    points, colors = data.files.points(), data.files.colors()
    rec.log("/world/cloud", rr.Points3D(points, colors=colors, radii=data.cached("radius", lambda: point_radius(points))),
            static=True)


def log_table(rec: rr.RecordingStream, data: SessionData) -> None:
    """The table top the simulated object stands on (sensor clouds have no known table)."""
    if data.inputs.get("source") == "points" or not data.files.has_points():
        return
    from ovgrasp_studio.simulation.table import TABLE_TOP_Z

    centre = data.files.points().mean(axis=0)
    rec.log("/world/table", rr.Boxes3D(centers=[[centre[0], centre[1], TABLE_TOP_Z - TABLE_THICKNESS / 2]],
                                       half_sizes=[[TABLE_HALF, TABLE_HALF, TABLE_THICKNESS / 2]],
                                       colors=[(200, 190, 175, 255)], fill_mode="solid"), static=True)


def log_camera_image(rec: rr.RecordingStream, data: SessionData) -> None:
    """The simulated RGB camera image as stored (PNG bytes, not re-encoded)."""
    if data.inputs.get("source") == "points":
        return
    image = data.files.camera_png()
    if image is not None:
        rec.log("/camera/rgb", rr.EncodedImage(contents=image, media_type="image/png"), static=True)
