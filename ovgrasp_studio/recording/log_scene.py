"""Static scene context: the observed cloud with its colours, the table, the camera image."""

from __future__ import annotations

import numpy as np
import rerun as rr

from ovgrasp_studio.escape import for_terminal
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
    if not data.ready(data.files.cloud_stage(), "points.npy", "colors.npy", what="the point cloud"):
        return
    points, colors = data.files.points(), data.files.colors()
    rec.log("/world/cloud", rr.Points3D(points, colors=colors, radii=data.cached("radius", lambda: point_radius(points))),
            static=True)


def _quaternion_z_to(normal) -> list[float]:
    """xyzw of the rotation taking +z to ``normal``."""
    n = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    axis = np.cross([0.0, 0.0, 1.0], n)
    s, c = np.linalg.norm(axis), float(n[2])
    if s < 1e-9:
        return [0.0, 0.0, 0.0, 1.0] if c > 0 else [1.0, 0.0, 0.0, 0.0]
    half = 0.5 * np.arctan2(s, c)
    return [*(axis / s * np.sin(half)).tolist(), float(np.cos(half))]


def log_table(rec: rr.RecordingStream, data: SessionData) -> None:
    """The table: the plane the scene segmentation fitted, a patch under the chosen instance
    (sessions before that stage: the simulated table at z = 0; sensor clouds then had none)."""
    if not data.files.has_points():
        return
    record = data.files.segmentation()
    if record is not None and not record.get("legacy"):
        if record.get("plane") is None:
            return
        plane = np.asarray(record["plane"], np.float64)
        normal = plane[:3]
        centre = data.files.points().astype(np.float64).mean(axis=0)
        centre = centre - (centre @ normal + plane[3]) * normal - normal * TABLE_THICKNESS / 2
        rec.log("/world/table", rr.Boxes3D(centers=[centre], half_sizes=[[TABLE_HALF, TABLE_HALF, TABLE_THICKNESS / 2]],
                                           quaternions=[_quaternion_z_to(normal)], colors=[(200, 190, 175, 255)],
                                           fill_mode="solid", labels=[f"fitted table z={record.get('table_z') or 0:.4f}"]),
                static=True)
        return
    if data.inputs.get("source") == "points":
        return
    from ovgrasp_studio.simulation.table import TABLE_TOP_Z

    centre = data.files.points().mean(axis=0)
    rec.log("/world/table", rr.Boxes3D(centers=[[centre[0], centre[1], TABLE_TOP_Z - TABLE_THICKNESS / 2]],
                                       half_sizes=[[TABLE_HALF, TABLE_HALF, TABLE_THICKNESS / 2]],
                                       colors=[(200, 190, 175, 255)], fill_mode="solid"), static=True)


SCENE_POINTS_SHOWN = 60_000       # the scene cloud is thinned to this for the recording


def log_segmentation(rec: rr.RecordingStream, data: SessionData) -> None:
    """The segment_scene stage: the plane's points, each cluster in its own colour, the chosen
    instance (and the rule and warnings as text)."""
    if not data.ready("segment_scene", "segmentation.json", what="the scene segmentation"):
        return
    record, labels, scene = data.files.segmentation(), data.files.scene_labels(), data.files.scene_cloud()
    if record.get("legacy") or labels is None or scene is None:
        return
    from ovgrasp_studio.perception.segment_scene import PLANE_LABEL

    step = max(1, len(labels) // SCENE_POINTS_SHOWN)
    pts, lab = scene.points[::step], labels[::step]
    radius = data.cached("radius", lambda: point_radius(data.files.points()))
    plane = lab == PLANE_LABEL
    rec.log("/world/segmentation/plane", rr.Points3D(pts[plane], colors=(120, 120, 110), radii=radius), static=True)
    clustered = lab >= 0
    palette = np.array([(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
                        (140, 86, 75), (227, 119, 194), (188, 189, 34)], np.uint8)
    rec.log("/world/segmentation/clusters", rr.Points3D(pts[clustered], colors=palette[lab[clustered] % len(palette)],
                                                        class_ids=lab[clustered], radii=radius), static=True)
    chosen = record.get("chosen")
    if chosen is not None:
        mine = lab == chosen
        rec.log("/world/segmentation/chosen", rr.Points3D(pts[mine], colors=(255, 255, 255), radii=1.5 * radius),
                static=True)
    t = for_terminal                               # the record is the session's text: one line each
    lines = [f"table_z: {t(record.get('table_z'))}", f"normal: {t(record.get('table_normal'))}",
             f"clusters: {len(record.get('clusters') or [])}", f"chosen: {t(chosen)}", f"rule: {t(record.get('rule'))}"]
    lines += [f"warning: {t(w)}" for w in record.get("warnings") or []]
    rec.log("/info/segmentation", rr.TextDocument("\n".join(lines)), static=True)


def log_camera_image(rec: rr.RecordingStream, data: SessionData) -> None:
    """The simulated RGB camera image as stored (PNG bytes, not re-encoded)."""
    if data.inputs.get("source") == "points":
        return
    image = data.files.camera_png()
    if image is not None:
        rec.log("/camera/rgb", rr.EncodedImage(contents=image, media_type="image/png"), static=True)
