"""Pinhole cameras in the OpenCV convention, and views around a table-top scene.

Camera frame (OpenCV): x right, y down, z forward along the optical axis. A pixel (u, v)
is indexed by column u and row v, with integer coordinates at pixel centres, so a
centred principal point is ((W - 1) / 2, (H - 1) / 2). ``Camera.pose`` is the
camera-to-world 4x4 transform. MuJoCo's convention differs; ``mujoco_pos_quat`` is the
only place that converts (see there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

DEFAULT_SIZE = (640, 480)            # (width, height) pixels
DEFAULT_FOV_Y = math.radians(45.0)
MIN_DEFAULT_DISTANCE = 0.3       # metres: about the near range of a wrist or table-top depth camera

# OpenCV camera axes expressed in MuJoCo camera axes (MuJoCo: x right, y up, -z forward):
# flipping y and z turns one into the other; the matrix is its own inverse.
CV_TO_MUJOCO = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self):
        if not (isinstance(self.width, (int, np.integer)) and isinstance(self.height, (int, np.integer))):
            raise InvalidInputError(f"image size must be integers, got {self.width!r} x {self.height!r}")
        if self.width < 8 or self.height < 8 or self.width > 8192 or self.height > 8192:
            raise InvalidInputError(f"image size {self.width}x{self.height} is out of range",
                                    hint="use between 8 and 8192 pixels per side, e.g. 640x480")
        values = (self.fx, self.fy, self.cx, self.cy)
        if not all(math.isfinite(v) for v in values) or self.fx <= 0 or self.fy <= 0:
            raise InvalidInputError(f"camera intrinsics must be finite with positive focal lengths, got {values}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        for name in ("fx", "fy", "cx", "cy"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @classmethod
    def from_fov(cls, fov_y: float = DEFAULT_FOV_Y, width: int = DEFAULT_SIZE[0],
                 height: int = DEFAULT_SIZE[1]) -> "Intrinsics":
        """Square pixels, centred principal point, vertical field of view ``fov_y`` (radians)."""
        if not (0.01 < fov_y < math.pi - 0.01):
            raise InvalidInputError(f"vertical field of view {fov_y} rad is out of range",
                                    hint="pass radians, e.g. math.radians(45)")
        f = 0.5 * height / math.tan(0.5 * fov_y)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, width, height)

    @property
    def fov_y(self) -> float:
        return 2.0 * math.atan(0.5 * self.height / self.fy)

    @property
    def size(self) -> tuple[int, int]:
        return (self.width, self.height)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1]], dtype=np.float64)

    def to_dict(self) -> dict:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy, "width": self.width, "height": self.height}

    @classmethod
    def from_dict(cls, d: dict) -> "Intrinsics":
        try:
            return cls(float(d["fx"]), float(d["fy"]), float(d["cx"]), float(d["cy"]), int(d["width"]), int(d["height"]))
        except (KeyError, TypeError, ValueError) as e:
            raise InvalidInputError(f"camera intrinsics record is malformed: {e!r}",
                                    hint="it needs fx, fy, cx, cy, width, height") from None


def _check_pose(pose) -> np.ndarray:
    T = np.asarray(pose, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InvalidInputError(f"camera pose must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0 or not np.allclose(T[3], [0, 0, 0, 1]):
        raise InvalidInputError("camera pose is not a rigid transform",
                                hint="pass [[R, t], [0, 0, 0, 1]] with R a rotation (orthonormal, det 1)")
    return T.copy()


@dataclass(frozen=True, eq=False)
class Camera:
    intrinsics: Intrinsics
    pose: np.ndarray        # (4, 4) float64 camera-to-world, OpenCV axes

    def __post_init__(self):
        if not isinstance(self.intrinsics, Intrinsics):
            raise InvalidInputError(f"camera intrinsics must be an Intrinsics, got {type(self.intrinsics).__name__}")
        object.__setattr__(self, "pose", _check_pose(self.pose))

    @classmethod
    def look_at(cls, eye, target, up=(0.0, 0.0, 1.0), intrinsics: Intrinsics | None = None) -> "Camera":
        """A camera at ``eye`` whose optical axis passes through ``target``; image 'up' follows ``up``."""
        eye, target, up = (np.asarray(v, dtype=np.float64).reshape(3) for v in (eye, target, up))
        forward = target - eye
        dist = np.linalg.norm(forward)
        if not np.isfinite(dist) or dist < 1e-6:
            raise InvalidInputError("look_at: eye and target coincide", hint="place the camera away from its target")
        z = forward / dist
        x = np.cross(z, up)
        if np.linalg.norm(x) < 1e-6:  # looking straight along 'up': any perpendicular will do
            x = np.cross(z, [0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)  # image rows run "down", i.e. against `up`
        pose = np.eye(4)
        pose[:3, :3] = np.stack([x, y, z], axis=1)
        pose[:3, 3] = eye
        return cls(intrinsics or Intrinsics.from_fov(), pose)

    @property
    def position(self) -> np.ndarray:
        return self.pose[:3, 3].copy()

    @property
    def world_to_camera(self) -> np.ndarray:
        R, t = self.pose[:3, :3], self.pose[:3, 3]
        out = np.eye(4)
        out[:3, :3] = R.T
        out[:3, 3] = -R.T @ t
        return out

    def project(self, points_world) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (M, 2) as (u, v) and depth along the optical axis (M,) of world points."""
        p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        T = self.world_to_camera
        pc = p @ T[:3, :3].T + T[:3, 3]
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.intrinsics.fx * pc[:, 0] / z + self.intrinsics.cx
            v = self.intrinsics.fy * pc[:, 1] / z + self.intrinsics.cy
        return np.stack([u, v], axis=1), z

    def mujoco_pos_quat(self) -> tuple[np.ndarray, np.ndarray]:
        """Position and (w, x, y, z) quaternion of this camera for MuJoCo.

        MuJoCo cameras look along their -z axis with +y up in the image; OpenCV's look
        along +z with +y down. Both share x (right), so R_mujoco = R_opencv @ diag(1, -1, -1).
        """
        R = self.pose[:3, :3] @ CV_TO_MUJOCO
        return self.pose[:3, 3].copy(), rotation_to_quat(R)

    def with_intrinsics(self, intrinsics: Intrinsics) -> "Camera":
        return Camera(intrinsics, self.pose)

    def to_dict(self) -> dict:
        return {"intrinsics": self.intrinsics.to_dict(), "pose": self.pose.tolist(), "convention": "opencv"}

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        if not isinstance(d, dict) or "intrinsics" not in d or "pose" not in d:
            raise InvalidInputError("camera record needs 'intrinsics' and 'pose'")
        if d.get("convention", "opencv") != "opencv":
            raise InvalidInputError(f"camera record uses convention {d['convention']!r}; only 'opencv' is understood")
        return cls(Intrinsics.from_dict(d["intrinsics"]), np.asarray(d["pose"], dtype=np.float64))


def rotation_to_quat(R: np.ndarray) -> np.ndarray:
    """(w, x, y, z) unit quaternion of a rotation matrix (Shepperd's method, w >= 0)."""
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


# --- views around a table-top scene -------------------------------------------------------

@dataclass(frozen=True)
class ViewRange:
    """Where random views come from: a spherical cap above the target (angles in radians)."""
    distance: tuple[float, float] = (0.35, 0.65)                     # metres from the target
    elevation: tuple[float, float] = (math.radians(25), math.radians(70))  # above the table plane
    azimuth: tuple[float, float] = (0.0, 2 * math.pi)                  # about world +z, from +x
    target_jitter: float = 0.02                                        # metres, per axis

    def __post_init__(self):
        (d0, d1), (e0, e1), (a0, a1) = self.distance, self.elevation, self.azimuth
        if not (0 < d0 <= d1):
            raise InvalidInputError(f"view distance range {self.distance} must be positive and ordered")
        if not (-math.pi / 2 <= e0 <= e1 <= math.pi / 2):
            raise InvalidInputError(f"view elevation range {self.elevation} must lie within [-pi/2, pi/2] rad, ordered")
        if not a0 <= a1 or self.target_jitter < 0:
            raise InvalidInputError("view azimuth range must be ordered and target_jitter non-negative")


def view_from_angles(target, distance: float, elevation: float, azimuth: float,
                     intrinsics: Intrinsics | None = None) -> Camera:
    """A camera on a sphere around ``target``, looking at it with world +z as image 'up'."""
    target = np.asarray(target, dtype=np.float64).reshape(3)
    offset = distance * np.array([math.cos(elevation) * math.cos(azimuth),
                                  math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])
    return Camera.look_at(target + offset, target, intrinsics=intrinsics)


def default_view(target, *, radius: float = 0.1, intrinsics: Intrinsics | None = None) -> Camera:
    """The canonical front-above view: 45 deg elevation from the -y side, far enough to frame ``radius``."""
    intrinsics = intrinsics or Intrinsics.from_fov()
    half_fov = 0.5 * min(intrinsics.fov_y, 2 * math.atan(0.5 * intrinsics.width / intrinsics.fx))
    distance = max(MIN_DEFAULT_DISTANCE, 1.6 * radius / math.tan(half_fov))
    return view_from_angles(target, distance, math.radians(45), -math.pi / 2, intrinsics)


def framing_view(points, *, elevation: float = math.radians(45), azimuth: float = -math.pi / 2,
                 fill: float = 0.7, intrinsics: Intrinsics | None = None,
                 min_distance: float = MIN_DEFAULT_DISTANCE) -> Camera:
    """A camera at the given angles, aimed at the points' bounding-box centre, as close as
    it can be (but no closer than ``min_distance``) with every point inside the central
    ``fill`` fraction of the image. Tight framing gives small objects enough pixels."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not 0 < fill <= 1:
        raise InvalidInputError(f"fill must lie in (0, 1], got {fill}")
    intrinsics = intrinsics or Intrinsics.from_fov()
    lo, hi = points.min(axis=0), points.max(axis=0)
    target = 0.5 * (lo + hi)
    axes = view_from_angles(target, 1.0, elevation, azimuth, intrinsics).pose[:3, :3]  # distance-independent
    rel = (points - target) @ axes            # camera-axis coordinates relative to the target
    tan_x = fill * 0.5 * intrinsics.width / intrinsics.fx
    tan_y = fill * 0.5 * intrinsics.height / intrinsics.fy
    # A point at (x, y, z) relative to the target sits at depth d + z: it is in frame when
    # |x| <= tan_x (d + z) and |y| <= tan_y (d + z), and in front when d + z > 0.
    need = np.maximum(np.abs(rel[:, 0]) / tan_x, np.abs(rel[:, 1]) / tan_y) - rel[:, 2]
    distance = max(min_distance, float(need.max()), float((0.05 - rel[:, 2]).max()))
    return view_from_angles(target, distance, elevation, azimuth, intrinsics)


def random_views(n: int, rng: np.random.Generator, target, *, view_range: ViewRange = ViewRange(),
                 intrinsics: Intrinsics | None = None) -> list[Camera]:
    """``n`` cameras with directions uniform over the cap's area and distances uniform in range."""
    if n < 1:
        raise InvalidInputError(f"number of views must be positive, got {n}")
    target = np.asarray(target, dtype=np.float64).reshape(3)
    vr = view_range
    # Uniform on the sphere's area means sin(elevation) uniform, not elevation.
    s = rng.uniform(math.sin(vr.elevation[0]), math.sin(vr.elevation[1]), n)
    elevation = np.arcsin(s)
    azimuth = rng.uniform(vr.azimuth[0], vr.azimuth[1], n)
    distance = rng.uniform(vr.distance[0], vr.distance[1], n)
    jitter = rng.uniform(-vr.target_jitter, vr.target_jitter, (n, 3))
    return [view_from_angles(target + jitter[i], distance[i], elevation[i], azimuth[i], intrinsics) for i in range(n)]


def random_view(rng: np.random.Generator, target, **kwargs) -> Camera:
    return random_views(1, rng, target, **kwargs)[0]
