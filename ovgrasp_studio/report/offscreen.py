"""MuJoCo offscreen pictures on one GL context per process.

``mujoco.Renderer`` makes a GL context for every model: ~0.1 s, and with Mesa's llvmpipe the
first frame of each context compiles its shaders (~0.1 s more). The browser draws a close-up
per row, so the context is made once here and each model gets only its own MjrContext (~20 ms
once the model has no shadow map: render3d sets shadowsize 0). Freed at exit (OSMesa needs it).
"""

from __future__ import annotations

import atexit

import numpy as np

from ovgrasp_studio.perception import gl

gl.ensure_backend()

import mujoco  # noqa: E402

from ovgrasp_studio.errors import OvgraspError  # noqa: E402

_CONTEXT = None


def _context():
    global _CONTEXT
    if _CONTEXT is None:
        try:
            gl.preload_llvm_users()
            _CONTEXT = mujoco.GLContext(64, 64)
        except Exception as exc:
            raise OvgraspError(f"no OpenGL context for MuJoCo ({exc})", hint=gl.context_hint()) from None
        atexit.register(_free)
    _CONTEXT.make_current()
    return _CONTEXT


def _free() -> None:
    global _CONTEXT
    if _CONTEXT is not None:
        _CONTEXT.free()
        _CONTEXT = None


class Picture:
    """Renders one model's scene from free cameras (``with Picture(model, w, h) as p: p.rgb(data, cam)``)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        _context()
        self.model, self.width, self.height = model, int(width), int(height)
        try:
            self.mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        except Exception as exc:
            raise OvgraspError(f"MuJoCo could not set up the picture ({exc})", hint=gl.context_hint()) from None
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.mjr)
        self.scene = mujoco.MjvScene(model, maxgeom=2000)
        self.option = mujoco.MjvOption()
        self.rect = mujoco.MjrRect(0, 0, self.width, self.height)

    def __enter__(self) -> "Picture":
        return self

    def __exit__(self, *exc) -> None:
        self.mjr.free()

    def _draw(self, data, camera, segment: bool) -> np.ndarray:
        _context()
        mujoco.mjv_updateScene(self.model, data, self.option, None, camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
        self.scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment
        mujoco.mjr_render(self.rect, self.scene, self.mjr)
        out = np.empty((self.height, self.width, 3), np.uint8)
        mujoco.mjr_readPixels(out, None, self.rect, self.mjr)
        return np.flipud(out)

    def rgb(self, data, camera) -> np.ndarray:
        return self._draw(data, camera, False).copy()

    def geoms(self, data, camera) -> np.ndarray:
        """(H, W) geom id per pixel, -1 where no geom is drawn (a segmentation render)."""
        raw = self._draw(data, camera, True).astype(np.int64)
        segid = raw[..., 0] + raw[..., 1] * 256 + raw[..., 2] * 65536      # 0: background
        lookup = np.full(self.scene.ngeom + 1, -1, np.int64)
        for g in self.scene.geoms[:self.scene.ngeom]:
            if g.segid >= 0 and g.objtype == int(mujoco.mjtObj.mjOBJ_GEOM):
                lookup[g.segid + 1] = g.objid
        return lookup[np.clip(segid, 0, len(lookup) - 1)]
