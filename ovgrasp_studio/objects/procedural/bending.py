"""Bending helpers for flat, curved objects (spoons, forks, ladles, axe handles).

A part is first built straight and flat: along +u (= x) with its thickness along w (= z), then
its vertices are mapped onto a planar centreline. The map is smooth and one-to-one for
thicknesses small against the bend radius, so the refined mesh stays a valid solid.
"""

from __future__ import annotations

from collections.abc import Sequence

import manifold3d as m3
import numpy as np


class Centreline:
    """A planar curve through ``points`` (M, 2), parametrised by arclength u from points[0]."""

    def __init__(self, points: Sequence[Sequence[float]]):
        pts = np.asarray(points, dtype=np.float64)
        seg = np.diff(pts, axis=0)
        length = np.linalg.norm(seg, axis=1)
        self.points = pts
        self.u = np.concatenate([[0.0], np.cumsum(length)])
        tangents = seg / length[:, None]
        # vertex tangents: the mean of the neighbouring segments' directions
        vt = np.vstack([tangents[:1], tangents[:-1] + tangents[1:], tangents[-1:]])
        self.tangents = vt / np.linalg.norm(vt, axis=1, keepdims=True)

    @property
    def length(self) -> float:
        return float(self.u[-1])

    def at(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position (N, 2), unit tangent (N, 2)) at arclengths u; linear beyond both ends."""
        u = np.asarray(u, dtype=np.float64)
        t = np.stack([np.interp(u, self.u, self.tangents[:, k]) for k in range(2)], axis=1)
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        p = np.stack([np.interp(u, self.u, self.points[:, k]) for k in range(2)], axis=1)
        before, after = u < 0, u > self.u[-1]
        p[before] = self.points[0] + u[before, None] * self.tangents[0]
        p[after] = self.points[-1] + (u[after, None] - self.u[-1]) * self.tangents[-1]
        return p, t


def bend_xz(solid: m3.Manifold, line: Centreline, refine: float = 0.004) -> m3.Manifold:
    """Map a straight solid (length along x, thickness along z) onto ``line`` drawn in the xz plane:
    (u, y, w) -> P(u) + w N(u) + y e_y, N the tangent turned +90 deg (towards +z for a +x tangent)."""
    solid = solid.refine_to_length(refine)

    def warp(v: np.ndarray) -> np.ndarray:
        p, t = line.at(v[:, 0])
        n = np.stack([-t[:, 1], t[:, 0]], axis=1)
        out = np.empty_like(v)
        out[:, 0] = p[:, 0] + v[:, 2] * n[:, 0]
        out[:, 1] = v[:, 1]
        out[:, 2] = p[:, 1] + v[:, 2] * n[:, 1]
        return out

    return solid.warp_batch(warp)


def bend_xy(solid: m3.Manifold, line: Centreline, refine: float = 0.004) -> m3.Manifold:
    """As bend_xz, but the line is drawn in the xy plane and the solid's y is the offset across it
    (its z is kept): a handle curved in the table's plane."""
    solid = solid.refine_to_length(refine)

    def warp(v: np.ndarray) -> np.ndarray:
        p, t = line.at(v[:, 0])
        n = np.stack([-t[:, 1], t[:, 0]], axis=1)
        out = np.empty_like(v)
        out[:, 0] = p[:, 0] + v[:, 1] * n[:, 0]
        out[:, 1] = p[:, 1] + v[:, 1] * n[:, 1]
        out[:, 2] = v[:, 2]
        return out

    return solid.warp_batch(warp)


def regular_polygon(apothem: float, sides: int, flat_down: bool = True) -> m3.CrossSection:
    """A regular polygon with the given apothem (centre to the middle of a side). With
    ``flat_down`` one side faces -y, so a prism built with prism_between(up=+z) lies on a face."""
    r = apothem / np.cos(np.pi / sides)
    start = -np.pi / 2 - np.pi / sides if flat_down else -np.pi / 2
    a = start + 2 * np.pi * np.arange(sides) / sides
    return m3.CrossSection([np.stack([r * np.cos(a), r * np.sin(a)], axis=1)])


def rounded_polygon(apothem: float, sides: int, corner: float, segments: int = 4) -> m3.CrossSection:
    """A regular polygon (a side facing -y) with its corners rounded by ``corner``; the apothem is kept."""
    corner = min(corner, 0.45 * apothem)
    core = regular_polygon(apothem - corner, sides)
    return core.offset(corner, m3.JoinType.Round, circular_segments=segments * sides)


def section_points(section: m3.CrossSection, x: float, scale: float = 1.0, zc: float = 0.0, dy: float = 0.0) -> np.ndarray:
    """A section's outline (section x -> world y, section y -> world z) in the plane at ``x``,
    scaled about its centre, moved by dy and raised to height zc."""
    pts = np.vstack(section.to_polygons()) * scale
    return np.column_stack([np.full(len(pts), x), dy + pts[:, 0], zc + pts[:, 1]])


def star_ring(section: m3.CrossSection, n: int) -> np.ndarray:
    """(n, 2) points where rays from the origin at angles 2 pi k / n leave a convex section that
    contains the origin: every ring sampled so has matching points, ready to be lofted."""
    poly = max(section.to_polygons(), key=len).astype(np.float64)
    a, b = poly, np.roll(poly, -1, axis=0)
    theta = 2 * np.pi * np.arange(n) / n
    d = np.stack([np.cos(theta), np.sin(theta)], axis=1)                  # (n, 2)
    e = b - a                                                              # (m, 2)
    # solve t d = a + s e for every ray and edge: t = cross(a, e) / cross(d, e), s = cross(a, d) / cross(d, e)
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / den
        s = (a[None, :, 0] * d[:, None, 1] - a[None, :, 1] * d[:, None, 0]) / den
    t = np.where((np.abs(den) > 1e-15) & (s >= -1e-9) & (s <= 1 + 1e-9) & (t > 0), t, np.inf)
    return d * t.min(axis=1)[:, None]


def loft_x(stations: Sequence[tuple], zc: float = 0.0, n: int = 48) -> m3.Manifold:
    """A solid along +x through convex sections (each containing the section origin) at
    increasing x; stations are (x, section) or (x, section, dy), the section moved dy along y
    (a curved handle). Each section is sampled as a star ring of n points (48: the corners of
    hexagons and octagons with a side facing -y are sampled exactly) and consecutive rings
    are joined by quads, the ends closed by fans: one clean mesh (no slivers, which unions of
    overlapping hulls leave behind and CoACD can choke on)."""
    rings = []
    for x, section, *dy in stations:
        r = star_ring(section, n)
        rings.append(np.column_stack([np.full(n, x), r[:, 0] + (dy[0] if dy else 0.0), zc + r[:, 1]]))
    k = len(rings)
    verts = np.vstack(rings + [rings[0].mean(axis=0, keepdims=True), rings[-1].mean(axis=0, keepdims=True)])
    tris = []
    j = np.arange(n)
    jn = (j + 1) % n
    for i in range(k - 1):
        a, b = i * n + j, (i + 1) * n + j
        an, bn = i * n + jn, (i + 1) * n + jn
        tris += [np.stack([a, an, bn], 1), np.stack([a, bn, b], 1)]
    first, last = k * n, k * n + 1
    tris.append(np.stack([np.full(n, first), jn, j], 1))
    tris.append(np.stack([np.full(n, last), (k - 1) * n + j, (k - 1) * n + jn], 1))
    faces = np.vstack(tris)
    solid = m3.Manifold(m3.Mesh(vert_properties=verts.astype(np.float32), tri_verts=faces.astype(np.uint32)))
    if solid.is_empty() or solid.volume() < 0:
        raise ValueError("loft_x: the stations do not make a solid (check they increase in x)")
    return solid
