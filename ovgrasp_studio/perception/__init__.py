"""Observations: table-top scenes, MuJoCo RGB-D renders and partial point clouds.

``gl`` is imported first so MUJOCO_GL has a working default before mujoco loads. The
public names below load on first use, so ``from ovgrasp_studio.perception import
PointCloud`` does not pull in MuJoCo. Functions named like their module (observe,
backproject, downsample) are imported from the module: ``from
ovgrasp_studio.perception.observe import observe``.
"""

from ovgrasp_studio.perception import gl  # noqa: F401  (must stay first)
from ovgrasp_studio.lazy import lazy_exports  # noqa: E402

_EXPORTS = {
    "PointCloud": "cloud",
    "Intrinsics": "camera", "Camera": "camera", "ViewRange": "camera", "default_view": "camera", "framing_view": "camera",
    "random_view": "camera", "random_views": "camera", "view_from_angles": "camera",
    "TableSpec": "scene", "TableScene": "scene", "build_scene": "scene", "place_on_table": "scene",
    "TABLE_ID": "scene", "BACKGROUND_ID": "scene", "TABLE_TOP_Z": "scene",
    "SceneRenderer": "render", "RenderedFrame": "render", "render_views": "render",
    "depth_to_points": "backproject",
    "AugmentConfig": "augment", "NO_AUGMENT": "augment", "augment_cloud": "augment",
    "farthest_point_sample": "downsample", "voxel_downsample": "downsample",
    "read_cloud": "io", "write_cloud": "io", "read_ply": "io", "write_ply": "io", "read_npz": "io", "write_npz": "io",
    "Observation": "observe",
}
__all__ = sorted(_EXPORTS)

__getattr__ = lazy_exports(__name__, _EXPORTS)
