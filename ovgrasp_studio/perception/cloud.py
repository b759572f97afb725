"""The point cloud every stage above perception consumes.

Points are float32 metres in the world frame (table top at z = 0, +z up). ``object_id``
and ``part_id`` are simulation ground truth, kept for evaluation only: nothing in the
inference path may read them. A cloud from a real sensor has neither.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

DEFAULT_MIN_POINTS = 64
GRAY = 128  # colour given to points that come without one


def _as_float_array(name: str, value, n: int | None) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.floating):
        raise InvalidInputError(
            f"point cloud {name} must be a floating-point array, got dtype {arr.dtype}",
            hint=f"pass {name} as np.asarray(..., dtype=np.float32)",
        )
    if arr.ndim != 2 or arr.shape[1] != 3 or (n is not None and arr.shape[0] != n):
        expected = "(N, 3)" if n is None else f"({n}, 3)"
        raise InvalidInputError(
            f"point cloud {name} has shape {arr.shape}, expected {expected}",
            hint=f"{name} must hold one xyz row per point",
        )
    arr = arr.astype(np.float32, copy=False)
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        raise InvalidInputError(
            f"point cloud {name} has {int(bad.sum())} rows with NaN or inf (first at index {int(np.argmax(bad))})",
            hint="drop invalid sensor returns first, e.g. cloud = points[np.isfinite(points).all(axis=1)]",
        )
    return arr


def _as_label_array(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value)
    if not np.issubdtype(arr.dtype, np.integer):
        raise InvalidInputError(
            f"point cloud {name} must be an integer array, got dtype {arr.dtype}",
            hint=f"pass {name} as np.asarray(..., dtype=np.int32)",
        )
    if arr.shape != (n,):
        raise InvalidInputError(f"point cloud {name} has shape {arr.shape}, expected ({n},)",
                                hint=f"{name} needs one label per point")
    if arr.size and (arr.min() < np.iinfo(np.int32).min or arr.max() > np.iinfo(np.int32).max):
        raise InvalidInputError(f"point cloud {name} has labels outside the int32 range")
    return arr.astype(np.int32, copy=False)


@dataclass(frozen=True, eq=False)
class PointCloud:
    points: np.ndarray                       # (N, 3) float32, world frame, metres
    colors: np.ndarray | None = None         # (N, 3) uint8 RGB; None becomes mid-gray
    object_id: np.ndarray | None = None      # (N,) int32 ground truth: index into the scene's objects
    part_id: np.ndarray | None = None        # (N,) int32 ground truth: index into that object's part_names
    normals: np.ndarray | None = None        # (N, 3) float32 unit vectors, optional
    min_points: int = field(default=DEFAULT_MIN_POINTS, repr=False)

    def __post_init__(self):
        if self.min_points < 1:
            raise InvalidInputError(f"min_points must be at least 1, got {self.min_points}")
        if self.points is None or np.asarray(self.points).size == 0:
            raise InvalidInputError(
                "point cloud is empty (0 points)",
                hint="check that the object is in the camera's view and the depth image has valid pixels",
            )
        points = _as_float_array("points", self.points, None)
        n = len(points)
        if n < self.min_points:
            raise InvalidInputError(
                f"point cloud has {n} points, fewer than the minimum of {self.min_points}",
                hint="move the camera closer or raise the image resolution, or lower min_points deliberately",
            )
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen dataclass)
        set_("points", points)
        if self.colors is None:
            set_("colors", np.full((n, 3), GRAY, dtype=np.uint8))
        else:
            colors = np.asarray(self.colors)
            if colors.dtype != np.uint8:
                raise InvalidInputError(
                    f"point cloud colors must be uint8 RGB, got dtype {colors.dtype}",
                    hint="convert floats in [0, 1] with (c * 255).round().astype(np.uint8)",
                )
            if colors.shape != (n, 3):
                raise InvalidInputError(f"point cloud colors have shape {colors.shape}, expected ({n}, 3)",
                                        hint="give one RGB row per point")
            set_("colors", colors)
        for name in ("object_id", "part_id"):
            value = getattr(self, name)
            if value is not None:
                set_(name, _as_label_array(name, value, n))
        if self.normals is not None:
            set_("normals", _as_float_array("normals", self.normals, n))

    def __len__(self) -> int:
        return len(self.points)

    @property
    def has_ground_truth(self) -> bool:
        return self.object_id is not None

    def subset(self, index, *, min_points: int | None = None) -> "PointCloud":
        """The points at ``index`` (integer indices, repeats allowed, or a boolean mask of length N)."""
        index = np.asarray(index)
        if index.dtype == bool:
            if index.shape != (len(self),):
                raise InvalidInputError(f"boolean mask has shape {index.shape}, expected ({len(self)},)")
        elif not np.issubdtype(index.dtype, np.integer):
            raise InvalidInputError(f"subset index must be integers or a boolean mask, got dtype {index.dtype}")
        elif index.size and (index.min() < -len(self) or index.max() >= len(self)):
            raise InvalidInputError(f"subset index out of range for a cloud of {len(self)} points")
        take = lambda a: None if a is None else a[index]  # noqa: E731
        return PointCloud(
            points=self.points[index], colors=self.colors[index], object_id=take(self.object_id),
            part_id=take(self.part_id), normals=take(self.normals),
            min_points=self.min_points if min_points is None else min_points,
        )

    def transform(self, matrix) -> "PointCloud":
        """The cloud moved by a 4x4 rigid transform (normals rotate with it)."""
        T = np.asarray(matrix, dtype=np.float64)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise InvalidInputError(f"transform must be a finite 4x4 matrix, got shape {T.shape}")
        R, t = T[:3, :3], T[:3, 3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
            raise InvalidInputError("transform is not rigid: its 3x3 block is not a rotation",
                                    hint="pass a pose matrix [[R, t], [0, 0, 0, 1]] with R orthonormal, det 1")
        points = (self.points.astype(np.float64) @ R.T + t).astype(np.float32)
        normals = None if self.normals is None else (self.normals @ R.T.astype(np.float32))
        return replace(self, points=points, normals=normals)

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Plain arrays for an .npz (absent optional fields are left out)."""
        out = {"points": self.points, "colors": self.colors}
        for name in ("object_id", "part_id", "normals"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], *, min_points: int = DEFAULT_MIN_POINTS) -> "PointCloud":
        if "points" not in arrays:
            raise InvalidInputError("point cloud arrays have no 'points' entry",
                                    hint=f"found only: {', '.join(sorted(arrays)) or 'nothing'}")
        return cls(points=arrays["points"], colors=arrays.get("colors"), object_id=arrays.get("object_id"),
                   part_id=arrays.get("part_id"), normals=arrays.get("normals"), min_points=min_points)
