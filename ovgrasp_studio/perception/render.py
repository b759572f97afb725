"""Offscreen RGB, depth and segmentation renders of a TableScene through MuJoCo.

Depth is the distance along the optical axis (OpenCV z) in metres, 0 where no surface
was hit (the sky). Segmentation maps each pixel to an object index, TABLE_ID or
BACKGROUND_ID (scene.py), and, for object pixels, to the part index of that object.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

from ovgrasp_studio.perception import gl

import mujoco
import numpy as np

from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.perception.camera import Camera
from ovgrasp_studio.perception.scene import BACKGROUND_ID, TableScene


@dataclass(frozen=True, eq=False)
class RenderedFrame:
    rgb: np.ndarray             # (H, W, 3) uint8
    depth: np.ndarray           # (H, W) float32 metres, 0 = nothing hit
    segmentation: np.ndarray    # (H, W) int32 object index, TABLE_ID or BACKGROUND_ID
    part_segmentation: np.ndarray  # (H, W) int32 part index on object pixels, -1 elsewhere
    camera: Camera


class SceneRenderer:
    """One OpenGL context bound to one scene and image size; close it (or use ``with``)."""

    def __init__(self, scene: TableScene, size: tuple[int, int] = (640, 480), *, shadows: bool = False):
        width, height = int(size[0]), int(size[1])
        if width < 8 or height < 8:
            raise InvalidInputError(f"image size {width}x{height} is too small", hint="use e.g. 640x480")
        self.scene, self.size, self.shadows = scene, (width, height), shadows
        model = scene.model
        # The offscreen framebuffer is sized when the context is made; grow it to fit.
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        self._data = mujoco.MjData(model)
        try:
            gl.preload_llvm_users()
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as e:  # EGL/OSMesa failures surface as several exception types
            raise OvgraspError(
                f"could not create an OpenGL context for MuJoCo (MUJOCO_GL={gl.active_backend() or 'glfw'!r}): {e}",
                hint=gl.context_hint(),
            ) from None
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False

    def _place_camera(self, camera: Camera) -> None:
        K = camera.intrinsics
        if K.size != self.size:
            raise InvalidInputError(f"camera image size {K.size} differs from the renderer's {self.size}",
                                    hint="make the camera with Intrinsics.from_fov(width=..., height=...) to match")
        m, c = self.scene.model, self.scene.camera_id
        pos, quat = camera.mujoco_pos_quat()
        m.cam_pos[c], m.cam_quat[c] = pos, quat
        # Intrinsics in pixel units: the sensor is W x H "pixels" of size 1. MuJoCo's
        # principal point is the offset from the image centre, measured with flipped sign
        # (checked against back-projection to 1e-8 m, tests/test_perception_render.py).
        m.cam_sensorsize[c] = [K.width, K.height]
        m.cam_intrinsic[c] = [K.fx, K.fy, (K.width - 1) / 2 - K.cx, (K.height - 1) / 2 - K.cy]
        m.cam_resolution[c] = [K.width, K.height]
        mujoco.mj_forward(m, self._data)

    def render(self, camera: Camera) -> RenderedFrame:
        if self._renderer is None:
            raise OvgraspError("this SceneRenderer is closed", hint="make a new one")
        self._place_camera(camera)
        r, cam = self._renderer, self.scene.camera_id
        flags = r.scene.flags
        r.disable_depth_rendering()
        r.disable_segmentation_rendering()
        r.update_scene(self._data, camera=cam)
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        rgb = r.render()
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False  # depth and ids do not depend on shadows
        r.enable_depth_rendering()
        r.update_scene(self._data, camera=cam)
        depth = r.render().astype(np.float32)
        r.enable_segmentation_rendering()
        r.update_scene(self._data, camera=cam)
        seg = r.render()
        r.disable_segmentation_rendering()

        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        hit = geom >= 0
        segmentation = np.full(geom.shape, BACKGROUND_ID, dtype=np.int32)
        part = np.full(geom.shape, -1, dtype=np.int32)
        segmentation[hit] = self.scene.geom_object[geom[hit]]
        part[hit] = self.scene.geom_part[geom[hit]]
        depth[seg[..., 0] < 0] = 0.0  # sky: the far plane is not a measurement
        return RenderedFrame(rgb=rgb, depth=depth, segmentation=segmentation, part_segmentation=part, camera=camera)

    def close(self) -> None:
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> "SceneRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # a safety net only; callers close explicitly
        try:
            self.close()
        except Exception:
            pass


def render_views(scene: TableScene, cameras: Iterable[Camera], *, shadows: bool = False) -> list[RenderedFrame]:
    """Render each camera (all of one image size) with one context, closed before returning."""
    cameras = list(cameras)
    if not cameras:
        raise InvalidInputError("render_views needs at least one camera")
    with SceneRenderer(scene, cameras[0].intrinsics.size, shadows=shadows) as renderer:
        return [renderer.render(c) for c in cameras]


def render(scene: TableScene, camera: Camera, *, shadows: bool = False) -> RenderedFrame:
    return render_views(scene, [camera], shadows=shadows)[0]
