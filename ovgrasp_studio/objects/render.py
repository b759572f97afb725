"""Part-coloured picture of an object, without OpenGL.

Rays from a 3/4-view pinhole camera are cast with open3d's RaycastingScene (CPU, works
headless); each hit face is painted its part's colour, shaded by the face normal, and a
legend names the parts.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ovgrasp_studio.atomic import write_bytes
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.model import ObjectModel

# Distinct, colour-blind-friendly (Okabe-Ito, then tab10 extras).
PART_COLORS = np.array([
    (230, 159, 0), (86, 180, 233), (0, 158, 115), (213, 94, 0), (204, 121, 167),
    (0, 114, 178), (240, 228, 66), (127, 127, 127), (148, 103, 189), (140, 86, 75),
], dtype=np.float32)
BACKGROUND = (250, 250, 250)
VIEW_ELEVATION_DEG = 35.0      # camera above the object, looking down at it


def view_direction(azimuth_deg: float) -> np.ndarray:
    """Unit vector from the object towards the camera; azimuth from +x towards +y."""
    az, el = np.radians(azimuth_deg), np.radians(VIEW_ELEVATION_DEG)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def part_color(index: int) -> tuple[int, int, int]:
    return tuple(int(c) for c in PART_COLORS[index % len(PART_COLORS)])


def _camera_rays(obj: ObjectModel, width: int, height: int, fov_deg: float, azimuth_deg: float):
    import open3d as o3d

    lo, hi = obj.mesh.bounds
    center = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo)) / 2
    vfov = np.degrees(2 * np.arctan(np.tan(np.radians(fov_deg) / 2) * height / width))
    dist = 1.1 * radius / np.sin(np.radians(min(fov_deg, vfov)) / 2)
    eye = center + dist * view_direction(azimuth_deg)
    rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
        fov_deg=fov_deg,
        center=o3d.core.Tensor(center.astype(np.float32)),
        eye=o3d.core.Tensor(eye.astype(np.float32)),
        up=o3d.core.Tensor(np.array([0, 0, 1], dtype=np.float32)),
        width_px=width, height_px=height,
    )
    # open3d's pinhole grid starts at the bottom-right pixel; flip it to image order
    # (row 0 at the top, column 0 on the left) so +z is up and the camera's right is right.
    rays = o3d.core.Tensor(np.ascontiguousarray(rays.numpy()[::-1, ::-1]))
    return rays, eye - center


def render_parts(obj: ObjectModel, width: int = 640, height: int = 480, fov_deg: float = 40.0,
                 azimuth_deg: float = -55.0, legend: bool = True) -> np.ndarray:
    """(height, width, 3) uint8 image of the object, each part in its own colour, seen from a
    3/4 view (the default azimuth looks from front-right, where procedural handles point)."""
    import open3d as o3d

    if width < 16 or height < 16:
        raise InvalidInputError(f"image size {width}x{height} is too small", hint="use at least 16x16 pixels")
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(obj.mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(obj.mesh.faces.astype(np.uint32)))
    rays, to_camera = _camera_rays(obj, width, height, fov_deg, azimuth_deg)
    hit = scene.cast_rays(rays)
    prim = hit["primitive_ids"].numpy().astype(np.int64)
    valid = prim != o3d.t.geometry.RaycastingScene.INVALID_ID
    image = np.empty((height, width, 3), dtype=np.float32)
    image[:] = BACKGROUND
    faces = prim[valid]
    normals = obj.mesh.face_normals[faces]
    light = to_camera / np.linalg.norm(to_camera) + np.array([0.0, 0.0, 0.6])
    light /= np.linalg.norm(light)
    # abs(): open meshes from users may have inward normals; both sides are shaded alike.
    shade = 0.35 + 0.65 * np.abs(normals @ light)
    image[valid] = PART_COLORS[obj.face_part[faces] % len(PART_COLORS)] * shade[:, None]
    out = Image.fromarray(np.clip(image, 0, 255).astype(np.uint8))
    if legend:
        _draw_legend(out, obj)
    return np.asarray(out)


def _draw_legend(image: Image.Image, obj: ObjectModel) -> None:
    draw = ImageDraw.Draw(image)
    font = ImageFont.load_default()
    size = max(10, image.height // 32)
    x, y = 8, 8
    draw.text((x, y), obj.name, fill=(20, 20, 20), font=font)
    y += size + 6
    counts = np.bincount(obj.face_part, minlength=len(obj.part_names))
    for index, part in enumerate(obj.part_names):
        if counts[index] == 0:
            continue
        draw.rectangle([x, y, x + size, y + size], fill=part_color(index), outline=(40, 40, 40))
        draw.text((x + size + 6, y), part, fill=(20, 20, 20), font=font)
        y += size + 4


def save_parts_png(obj: ObjectModel, path: str | Path, width: int = 640, height: int = 480,
                   azimuth_deg: float = -55.0) -> Path:
    """Render ``obj`` and write it as a PNG (atomically); returns the path."""
    path = Path(path)
    buffer = io.BytesIO()
    Image.fromarray(render_parts(obj, width, height, azimuth_deg=azimuth_deg)).save(buffer, format="PNG")
    write_bytes(path, buffer.getvalue())
    return path
