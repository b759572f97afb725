"""A virtual pinhole camera for the views rendered from a point cloud.

Convention (OpenCV): camera x right, y down, z forward; ``world_to_camera`` maps world points
into that frame. Pixel (row i, column j) has its centre at u = j, v = i, so a point projects to
pixel (round(v), round(u)). Units: metres and pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.errors import InvalidInputError


@dataclass(frozen=True, eq=False)
class ViewCamera:
    K: np.ndarray                  # (3,3) float64 intrinsics
    world_to_camera: np.ndarray    # (4,4) float64 rigid transform
    width: int
    height: int

    @classmethod
    def look_at(cls, eye, target, up=(0.0, 0.0, 1.0), *, fov_y: float, width: int, height: int) -> "ViewCamera":
        """A camera at ``eye`` looking at ``target`` with image rows aligned to -``up``; fov_y in radians."""
        eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
        forward = target - eye
        if np.linalg.norm(forward) < 1e-12:
            raise InvalidInputError("camera eye and target coincide", hint="place the camera away from the target")
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, up)
        if np.linalg.norm(right) < 1e-9:               # looking straight along up: pick any right
            right = np.cross(forward, [1.0, 0.0, 0.0] if abs(forward[0]) < 0.9 else [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, -R @ eye
        f = 0.5 * height / np.tan(0.5 * fov_y)
        K = np.array([[f, 0.0, 0.5 * (width - 1)], [0.0, f, 0.5 * (height - 1)], [0.0, 0.0, 1.0]])
        return cls(K=K, world_to_camera=T, width=int(width), height=int(height))

    @property
    def position(self) -> np.ndarray:
        """Camera centre in the world frame."""
        R, t = self.world_to_camera[:3, :3], self.world_to_camera[:3, 3]
        return -R.T @ t

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World points (N,3) → (uv (N,2) pixel coordinates, depth (N,) along z, in_frame (N,) bool).

        in_frame: in front of the camera and rounding to a pixel inside the image. Occlusion is
        not tested here (see View.visible).
        """
        p = np.asarray(points, dtype=np.float64)
        cam = p @ self.world_to_camera[:3, :3].T + self.world_to_camera[:3, 3]
        z = cam[:, 2]
        safe = np.where(z > 1e-9, z, 1.0)
        uv = (cam[:, :2] / safe[:, None]) * self.K[[0, 1], [0, 1]] + self.K[:2, 2]
        px = np.rint(uv)
        in_frame = (z > 1e-9) & (px[:, 0] >= 0) & (px[:, 0] < self.width) & (px[:, 1] >= 0) & (px[:, 1] < self.height)
        return uv.astype(np.float32), z.astype(np.float32), in_frame

    def to_dict(self) -> dict:
        return {"K": self.K.tolist(), "world_to_camera": self.world_to_camera.tolist(),
                "width": self.width, "height": self.height}

    @classmethod
    def from_dict(cls, d: dict) -> "ViewCamera":
        return cls(K=np.asarray(d["K"], dtype=np.float64), world_to_camera=np.asarray(d["world_to_camera"], dtype=np.float64),
                   width=int(d["width"]), height=int(d["height"]))
