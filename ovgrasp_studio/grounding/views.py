"""Multi-view images rendered from the point cloud itself (paper, Sec. III-B.1).

The paper renders views for SAM from the observed cloud P; each View keeps the pixel → point
index map so a 2D mask lifts back to points of P (Eq. 3) without re-projection. Points are
splatted as depth-sorted disks with a z-buffer: a disk's radius in pixels is
``radius_scale × spacing × f / z`` (spacing = sqrt(surface area per point), from the 8-neighbour radius),
so neighbouring disks overlap and the surface shows no holes at any resolution or distance;
remaining pinholes, through which a farther surface would show, are filled from the nearer
surface around them (``fill_pinholes``).

Camera layout (deterministic): V cameras on a circle around and above the cloud centroid,
azimuths ``azimuth0 + 2πk/V`` measured from world +x towards +y, elevation above the world
x-y plane (``up`` = +z), at the distance where the cloud's bounding sphere fills the fov;
then each camera zooms (K only) so the cloud fills ``fill`` of its image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.camera import ViewCamera
from ovgrasp_studio.grounding.normals import estimate_normals, neighbourhoods, point_spacing


@dataclass(frozen=True, eq=False)
class View:
    rgb: np.ndarray            # (H,W,3) uint8, background where no point lands
    depth: np.ndarray          # (H,W) float32 metres along the camera z; inf where empty
    index: np.ndarray          # (H,W) int32 index into the rendered points; -1 where empty
    camera: ViewCamera
    azimuth: float             # radians
    elevation: float           # radians
    point_spacing: float       # metres, sqrt(surface area per point) of the cloud

    @property
    def size(self) -> tuple[int, int]:
        """(height, width)."""
        return self.index.shape

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """See ViewCamera.project: (uv (N,2), depth (N,), in_frame (N,))."""
        return self.camera.project(points)

    def visible(self, points: np.ndarray, tolerance: float | None = None) -> np.ndarray:
        """(N,) bool: the point projects into the image and is not behind the drawn surface.

        A point counts as visible when its depth is within ``tolerance`` (default 3 point
        spacings) of the z-buffer at its pixel: a front-surface point hidden only by its
        neighbours' overlapping disks is still visible, and every point in the index map is.
        ``points`` must be the rendered cloud (the index map refers to its rows).
        """
        uv, z, ok = self.project(points)
        tol = 3.0 * self.point_spacing if tolerance is None else float(tolerance)
        px = np.rint(uv[ok]).astype(np.int64)
        out = np.zeros(len(z), dtype=bool)
        out[ok] = z[ok] <= self.depth[px[:, 1], px[:, 0]] + tol
        drawn = self.index[self.index >= 0]
        out[drawn[drawn < len(out)]] = True           # a point that won any pixel is visible
        return out

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Plain arrays for an .npz (see from_arrays)."""
        return {"rgb": self.rgb, "depth": self.depth, "index": self.index, "K": self.camera.K,
                "world_to_camera": self.camera.world_to_camera,
                "angles": np.array([self.azimuth, self.elevation, self.point_spacing])}

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray]) -> "View":
        h, w = a["index"].shape
        cam = ViewCamera(K=np.asarray(a["K"], np.float64), world_to_camera=np.asarray(a["world_to_camera"], np.float64),
                         width=w, height=h)
        az, el, sp = (float(x) for x in a["angles"])
        return cls(rgb=a["rgb"], depth=a["depth"], index=a["index"], camera=cam, azimuth=az, elevation=el, point_spacing=sp)


def view_cameras(center: np.ndarray, radius: float, n_views: int = 6, *, width: int = 256, height: int = 256,
                 fov_y: float = np.deg2rad(40.0), elevation: float | tuple = np.deg2rad(35.0),
                 azimuth0: float = 0.0, margin: float = 1.05, up=(0.0, 0.0, 1.0)) -> list[tuple[ViewCamera, float, float]]:
    """The deterministic ring of cameras: [(camera, azimuth, elevation)] around ``center``."""
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    # Two horizontal axes orthogonal to up; for up = +z they are world +x and +y.
    ex = np.array([1.0, 0.0, 0.0]) - up * up[0]
    if np.linalg.norm(ex) < 1e-6:
        ex = np.array([0.0, 1.0, 0.0]) - up * up[1]
    ex /= np.linalg.norm(ex)
    ey = np.cross(up, ex)
    fov_min = min(fov_y, 2 * np.arctan(np.tan(fov_y / 2) * width / height))
    distance = margin * max(radius, 1e-6) / np.sin(fov_min / 2)
    elevations = np.broadcast_to(np.asarray(elevation, dtype=np.float64), (n_views,))
    out = []
    for k in range(n_views):
        az, el = azimuth0 + 2 * np.pi * k / n_views, float(elevations[k])
        direction = np.cos(el) * (np.cos(az) * ex + np.sin(az) * ey) + np.sin(el) * up
        cam = ViewCamera.look_at(center + distance * direction, center, up, fov_y=fov_y, width=width, height=height)
        out.append((cam, float(az), el))
    return out


def frame_points(cam: ViewCamera, points: np.ndarray, fill: float = 0.9) -> ViewCamera:
    """The same camera with K changed so the points' projection is centred and spans ``fill``
    of the image along its binding axis (all points stay in front of the camera)."""
    p = points @ cam.world_to_camera[:3, :3].T + cam.world_to_camera[:3, 3]
    xn = p[:, :2] / p[:, 2:3]                                 # normalised image coordinates
    lo, hi = xn.min(axis=0), xn.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    f = fill * min(cam.width / span[0], cam.height / span[1])
    mid = 0.5 * (lo + hi)
    K = np.array([[f, 0.0, 0.5 * (cam.width - 1) - f * mid[0]],
                  [0.0, f, 0.5 * (cam.height - 1) - f * mid[1]],
                  [0.0, 0.0, 1.0]])
    return ViewCamera(K=K, world_to_camera=cam.world_to_camera, width=cam.width, height=cam.height)


def render_views(points: np.ndarray, colors: np.ndarray, n_views: int = 6, image_size: int | tuple[int, int] = 256, *,
                 normals: np.ndarray | None = None, fov_y: float = np.deg2rad(40.0),
                 elevation: float | tuple = np.deg2rad(35.0), azimuth0: float = 0.0, radius_scale: float = 1.0,
                 max_radius: int = 8, close_gaps: bool = True, fill: float = 0.9, shading: float = 0.5,
                 background=(255, 255, 255), up=(0.0, 0.0, 1.0)) -> list[View]:
    """Render ``n_views`` splatted views of a colored cloud. image_size: side, or (width, height).

    fill in (0, 1]: zoom and re-centre each camera (focal length and principal point) so the
    cloud's projection spans this fraction of the image's width or height, whichever binds
    first; a tall bottle then fills the frame instead of a strip of it. fill=0 keeps the
    bounding-sphere framing. shading in [0, 1] darkens each point by ``1 - shading × (1 - |n·d|)``
    (d: direction to the camera, n: PCA normal) so SAM sees the surface's shape and not only
    flat color regions.
    """
    points, colors = _check_cloud(points, colors)
    width, height = (image_size, image_size) if np.isscalar(image_size) else image_size
    if not 0.0 <= fill <= 1.0:
        raise InvalidInputError(f"fill must lie in [0, 1], got {fill}", hint="0.9 leaves a small margin; 0 disables zoom")
    if n_views < 1 or min(width, height) < 8:
        raise InvalidInputError(f"need n_views >= 1 and an image of at least 8 px, got {n_views} views of {width}x{height}",
                                hint="use e.g. n_views=6, image_size=256")
    dist, idx = neighbourhoods(points, 16)
    spacing = point_spacing(dist[:, :9])
    if shading > 0 and normals is None:
        normals = estimate_normals(points, idx=idx)
    center = points.mean(axis=0)
    radius = float(np.sqrt(((points - center) ** 2).sum(axis=1).max()))
    views = []
    for cam, az, el in view_cameras(center, radius, n_views, width=width, height=height, fov_y=fov_y,
                                    elevation=elevation, azimuth0=azimuth0, up=up):
        if fill > 0:
            cam = frame_points(cam, points, fill)
        uv, z, ok = cam.project(points)
        radius_px = np.clip(radius_scale * spacing * cam.K[0, 0] / np.maximum(z, 1e-9), 0.0, max_radius)
        index, depth = splat(uv, z, ok, radius_px, width, height)
        if close_gaps:
            disk = float(np.median(radius_px[ok]))
            index, depth = fill_pinholes(index, depth, tolerance=3.0 * spacing,
                                         reach=int(np.clip(np.ceil(2 * disk), 2, 2 * max_radius)),
                                         crack_reach=int(np.clip(np.ceil(disk), 2, max_radius)))
        rgb = _shade(points, colors, normals, cam.position, shading, index, background)
        views.append(View(rgb=rgb, depth=depth, index=index, camera=cam, azimuth=az, elevation=el, point_spacing=spacing))
    return views


def splat(uv: np.ndarray, z: np.ndarray, ok: np.ndarray, radius_px: np.ndarray, width: int,
          height: int) -> tuple[np.ndarray, np.ndarray]:
    """Z-buffered disks: (index (H,W) int32 of the nearest covering point or -1, its depth or inf).

    Points are ranked by depth once; every disk pixel takes the minimum rank (np.minimum.at),
    so the nearest point wins without a per-point loop. The buffer is padded by the largest
    radius so disk pixels never need a bounds test; the padding is cropped at the end.
    """
    sel = np.flatnonzero(ok)
    if len(sel) == 0:
        return np.full((height, width), -1, np.int32), np.full((height, width), np.inf, np.float32)
    order = sel[np.argsort(z[sel], kind="stable")]          # nearest first
    r2 = np.maximum(radius_px[order], 0.5) ** 2               # the centre pixel is always drawn
    reach = int(np.ceil(np.sqrt(r2.max())))
    pw = width + 2 * reach
    dy, dx = np.mgrid[-reach:reach + 1, -reach:reach + 1]
    d2 = (dx * dx + dy * dy).ravel()
    keep = d2 <= r2.max()
    d2, step = d2[keep], (dy * pw + dx).ravel()[keep].astype(np.int32)
    px = np.rint(uv[order]).astype(np.int32) + reach
    centre = px[:, 1] * pw + px[:, 0]
    inside = d2[None, :] <= r2[:, None]                       # (P, O) disk membership
    flat = (centre[:, None] + step[None, :])[inside]
    rank = np.repeat(np.arange(len(order), dtype=np.int32), inside.sum(axis=1))    # row = depth rank
    best = np.full((height + 2 * reach) * pw, len(order), dtype=np.int32)
    np.minimum.at(best, flat, rank)
    best = best.reshape(height + 2 * reach, pw)[reach:reach + height, reach:reach + width]
    hit = best < len(order)
    index = np.where(hit, order[np.minimum(best, len(order) - 1)], -1).astype(np.int32)
    depth = np.where(hit, z[np.maximum(index, 0)], np.inf).astype(np.float32)
    return index, depth


_NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def fill_pinholes(index: np.ndarray, depth: np.ndarray, tolerance: float, reach: int = 6,
                  crack_reach: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Hide what shows through the gaps between disks, and close those gaps.

    A pixel (empty, or drawn) is a gap when a nearer surface (nearer by more than
    ``tolerance``) encloses it: a *hole* has one within ``reach`` on all four sides (left,
    right, up, down); a *crack* has one within ``crack_reach`` on both sides along at least
    three of the four lines through it (horizontal, vertical, two diagonals). A farther surface
    next to a nearer one's silhouette is enclosed on one side only, and a real opening wider
    than 2 × reach (a mug handle's hole) or a slit wider than 2 × crack_reach is not enclosed,
    so those stay. Gaps take the point of the nearest drawn neighbour, growing inwards.
    """
    h, w = depth.shape
    size = reach + 1                    # one-sided windows [x, x + reach] and [x - reach, x]
    limit = depth - tolerance           # the pixel itself never passes the test, so it may be in its window
    hole = np.ones((h, w), dtype=bool)
    for axis in (0, 1):
        for origin in (-(size // 2), reach - size // 2):
            hole &= minimum_filter1d(depth, size, axis=axis, origin=origin, mode="constant", cval=np.inf) < limit
    pd = np.pad(depth, crack_reach, constant_values=np.inf)
    nearer = {}
    ray = np.empty((h, w), dtype=np.float32)
    for dy, dx in _NEIGHBOURS:
        ray.fill(np.inf)
        for k in range(1, crack_reach + 1):
            o = crack_reach
            np.minimum(ray, pd[o + k * dy:o + k * dy + h, o + k * dx:o + k * dx + w], out=ray)
        nearer[dy, dx] = ray < limit
    lines = sum((nearer[d] & nearer[-d[0], -d[1]]).astype(np.int8) for d in ((0, 1), (1, 0), (1, 1), (1, -1)))
    gap = hole | (lines >= 3)
    if not gap.any():
        return index, depth
    index = np.where(gap, -1, index).astype(np.int32)
    depth = np.where(gap, np.inf, depth).astype(np.float32)

    def shifted(padded, dy, dx):        # view of padded[y + dy, x + dx] for a 1-pixel pad
        return padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]

    for _ in range(2 * reach):          # grow the surrounding surface into the gaps
        pd, pi = np.pad(depth, 1, constant_values=np.inf), np.pad(index, 1, constant_values=-1)
        best_d = np.full((h, w), np.inf, dtype=np.float32)
        best_i = np.full((h, w), -1, dtype=np.int32)
        for dy, dx in _NEIGHBOURS:
            nd = shifted(pd, dy, dx)
            closer = gap & (nd < best_d)
            best_d[closer] = nd[closer]
            best_i[closer] = shifted(pi, dy, dx)[closer]
        take = best_i >= 0
        index[take], depth[take] = best_i[take], best_d[take]
        gap &= ~take
        if not gap.any() or not take.any():
            break
    return index, depth


def _shade(points, colors, normals, eye, shading, index, background) -> np.ndarray:
    """Per-point headlight shading (cheaper than per pixel), then a gather through the index map."""
    h, w = index.shape
    shaded = colors
    if shading > 0:
        to_eye = eye[None, :] - points
        lambert = np.abs((normals * to_eye).sum(axis=1)) / np.maximum(np.linalg.norm(to_eye, axis=1), 1e-12)
        shaded = np.clip(colors * (1.0 - shading * (1.0 - lambert))[:, None] + 0.5, 0, 255).astype(np.uint8)
    palette = np.vstack([shaded, np.asarray(background, dtype=np.uint8)[None]])   # index -1 → background
    return palette[index].reshape(h, w, 3)


def _check_cloud(points, colors) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise InvalidInputError(f"points must have shape (N,3) with N >= 1, got {points.shape}",
                                hint="pass the cloud's xyz coordinates in metres")
    points = points.astype(np.float64)
    if not np.isfinite(points).all():
        raise InvalidInputError(f"points contain {int((~np.isfinite(points)).any(axis=1).sum())} NaN/inf rows",
                                hint="drop invalid depth pixels before rendering views")
    colors = np.asarray(colors)
    if colors.shape != points.shape:
        raise InvalidInputError(f"colors must have shape {points.shape} like points, got {colors.shape}",
                                hint="one RGB color per point")
    if colors.dtype != np.uint8:
        if np.issubdtype(colors.dtype, np.floating) and colors.size and colors.min() >= 0 and colors.max() <= 1:
            colors = np.rint(colors * 255)
        elif colors.size and (colors.min() < 0 or colors.max() > 255):
            raise InvalidInputError("colors must be uint8 0..255 (or floats in 0..1)",
                                    hint=f"got values in [{colors.min()}, {colors.max()}]")
        colors = colors.astype(np.uint8)
    return points, colors
