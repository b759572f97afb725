"""Small manifold3d solid builders used by the procedural categories.

Every function returns a watertight ``manifold3d.Manifold`` in metres. Profiles for
solids of revolution are (radius, height) points; revolution is about +z.
"""

from __future__ import annotations

from collections.abc import Sequence

import manifold3d as m3
import numpy as np

TUBE_SEGMENTS = 16      # around a handle tube: round enough to look right, cheap to decompose
REVOLVE_SEGMENTS = 48   # around a cup, bottle or bowl


def polygon(points: Sequence[Sequence[float]]) -> m3.CrossSection:
    """A simple 2D polygon; orientation is fixed to counter-clockwise (manifold fills positive)."""
    pts = np.asarray(points, dtype=np.float64)
    x, y = pts[:, 0], pts[:, 1]
    signed_area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    if signed_area < 0:
        pts = pts[::-1]
    return m3.CrossSection([pts])


def revolve(profile: Sequence[Sequence[float]], segments: int = REVOLVE_SEGMENTS) -> m3.Manifold:
    return m3.Manifold.revolve(polygon(profile), segments)


def _offset_line(p0: np.ndarray, p1: np.ndarray, dist: float) -> tuple[np.ndarray, np.ndarray]:
    """Point and direction of the segment p0->p1 shifted ``dist`` to its left (the inside of a shell)."""
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    return p0 + dist * np.array([-d[1], d[0]]), d


def _intersect(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    (pa, da), (pb, db) = a, b
    s = np.linalg.solve(np.column_stack([da, -db]), pb - pa)
    return pa + s[0] * da


def shell_inner(outer: Sequence[Sequence[float]], thickness: Sequence[float]) -> np.ndarray:
    """Inner surface of an open-topped shell whose outer profile runs from the axis to the rim.

    ``outer[0]`` lies on the axis (radius 0), ``outer[-1]`` is the outer rim point; segment i is
    offset inwards by ``thickness[i]`` (so the floor can be thicker than the wall). The inner
    profile starts on the axis and ends at the rim height.
    """
    pts = np.asarray(outer, dtype=np.float64)
    lines = [_offset_line(pts[i], pts[i + 1], thickness[i]) for i in range(len(pts) - 1)]
    inner = [_intersect(lines[0], (np.zeros(2), np.array([0.0, 1.0])))]         # axis
    inner += [_intersect(lines[i - 1], lines[i]) for i in range(1, len(lines))]  # mitred corners
    inner.append(_intersect(lines[-1], (np.array([0.0, pts[-1, 1]]), np.array([1.0, 0.0]))))  # rim height
    return np.array(inner)


def shell_profile(outer: Sequence[Sequence[float]], thickness: Sequence[float]) -> np.ndarray:
    """Closed (radius, z) polygon of an open-topped shell: outer profile, then inner reversed."""
    return np.vstack([np.asarray(outer, dtype=np.float64), shell_inner(outer, thickness)[::-1]])


def shell_cavity(outer: Sequence[Sequence[float]], thickness: Sequence[float], above: float = 0.05) -> m3.Manifold:
    """The empty space inside a shell, extended ``above`` over the rim: subtract it from parts
    attached to the outside (handles) so they never poke into the inside."""
    inner = shell_inner(outer, thickness)
    top = inner[-1, 1] + above
    profile = np.vstack([inner, [[inner[-1, 0], top], [0.0, top]]])
    return revolve(profile)


def rotation_z_to(direction: Sequence[float]) -> np.ndarray:
    """Rotation matrix taking +z onto ``direction`` (Rodrigues; exact for +-z)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(d @ z)
    if c > 1 - 1e-12:
        return np.eye(3)
    if c < -1 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(z, d)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def place(solid: m3.Manifold, rotation: np.ndarray, translation: Sequence[float]) -> m3.Manifold:
    return solid.transform(np.column_stack([rotation, np.asarray(translation, dtype=np.float64)]))


def cylinder_between(p0, p1, radius: float, segments: int = TUBE_SEGMENTS, radius_end: float | None = None) -> m3.Manifold:
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    length = float(np.linalg.norm(p1 - p0))
    rod = m3.Manifold.cylinder(length, radius, radius if radius_end is None else radius_end, segments)
    return place(rod, rotation_z_to(p1 - p0), p0)


def prism_between(section: m3.CrossSection, p0, p1, up=(0.0, 0.0, 1.0), scale_end: float = 1.0) -> m3.Manifold:
    """Extrude a 2D section from p0 to p1. The section's local y axis is aligned with ``up``
    (projected perpendicular to the axis), its x axis with up x axis."""
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    y = np.asarray(up, dtype=np.float64)
    y = y - (y @ axis) * axis
    y /= np.linalg.norm(y)
    x = np.cross(y, axis)
    solid = m3.Manifold.extrude(section, float(np.linalg.norm(p1 - p0)), scale_top=(scale_end, scale_end))
    return place(solid, np.column_stack([x, y, axis]), p0)


def tube_arc_xz(center_xz, bend_radius: float, tube_radius: float, start_deg: float, sweep_deg: float,
                segments: int = REVOLVE_SEGMENTS, tube_segments: int = TUBE_SEGMENTS) -> m3.Manifold:
    """A bent tube in the y = 0 plane: centreline a circular arc of ``bend_radius`` around
    ``center_xz``, from angle ``start_deg`` over ``sweep_deg`` (angles from +x towards +z)."""
    section = m3.CrossSection.circle(tube_radius, tube_segments).translate((bend_radius, 0.0))
    # manifold3d spends all ``circular_segments`` on the swept angle, so scale them to the sweep.
    steps = max(3, round(segments * abs(sweep_deg) / 360.0))
    arc = m3.Manifold.revolve(section, steps, sweep_deg).rotate((0.0, 0.0, start_deg))
    return arc.rotate((90.0, 0.0, 0.0)).translate((center_xz[0], 0.0, center_xz[1]))


def rounded_rect(width: float, height: float, radius: float, segments: int = TUBE_SEGMENTS) -> m3.CrossSection:
    radius = min(radius, 0.49 * min(width, height))
    core = m3.CrossSection.square((width - 2 * radius, height - 2 * radius), center=True)
    return core.offset(radius, m3.JoinType.Round, circular_segments=segments)


def ellipse(width: float, height: float, segments: int = 24) -> m3.CrossSection:
    return m3.CrossSection.circle(1.0, segments).scale((width / 2, height / 2))


def box(size: Sequence[float], center: Sequence[float]) -> m3.Manifold:
    return m3.Manifold.cube(tuple(float(s) for s in size), center=True).translate(tuple(float(c) for c in center))


def slab(section: m3.CrossSection, z0: float, thickness: float) -> m3.Manifold:
    """Extrude a 2D xy section upwards from height z0: flat parts (blades, rings, plates)."""
    return m3.Manifold.extrude(section, thickness).translate((0.0, 0.0, z0))
