"""Shared pieces of the container categories (kettle, teapot, pitcher, pot, ...): not a category.

Round tubes along a path (handles, spouts, a bucket's bail) are unions of capsules (the hull
of two spheres), so bends are smooth and the ends rounded; side loop handles are such a tube
along half a superellipse from one wall point to another. ``swept_bar_xz`` sweeps a flattened
(rounded-rectangle) grip instead; ``domed_lid`` and ``spout_path`` build lids with knobs and
tapered spouts; ``open_shell_profile`` is an open vessel's wall with a thick, flat floor.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import manifold3d as m3
import numpy as np

from ovgrasp_studio.objects.procedural import solids

SPHERE_SEGMENTS = 16


def sphere(center, radius: float, segments: int = SPHERE_SEGMENTS) -> m3.Manifold:
    return m3.Manifold.sphere(float(radius), segments).translate(tuple(float(c) for c in center))


def capsule(p0, p1, r0: float, r1: float | None = None, segments: int = SPHERE_SEGMENTS) -> m3.Manifold:
    """The hull of a sphere of radius r0 at p0 and one of r1 (default r0) at p1: a rounded (tapered) rod."""
    return m3.Manifold.batch_hull([sphere(p0, r0, segments), sphere(p1, r0 if r1 is None else r1, segments)])


def tube_path(points: Sequence[Sequence[float]], radius, segments: int = SPHERE_SEGMENTS) -> m3.Manifold:
    """A round tube through ``points``; ``radius`` is one value or one per point (a taper)."""
    pts = np.asarray(points, dtype=np.float64)
    radii = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(pts),))
    pieces = [capsule(pts[i], pts[i + 1], radii[i], radii[i + 1], segments) for i in range(len(pts) - 1)]
    return m3.Manifold.batch_boolean(pieces, m3.OpType.Add)


def loop_path_xz(x_wall: Callable[[float], float], z_top: float, z_bot: float, reach: float,
                 squareness: float = 3.0, bury: float = 0.004, n: int = 15, sign: float = 1.0) -> np.ndarray:
    """Centreline (n, 3) of a side loop handle in the y = 0 plane, on the +x side (sign -1: -x).

    Half a superellipse |dx/reach|^s + |dz/half|^s = 1 around the wall point at mid-height, so
    the grip bar's centre lies ``reach`` beyond the wall there; both ends are buried ``bury``
    inside the wall where the wall is at their heights (``x_wall(z)``: the wall's radius).
    """
    z_mid, half = 0.5 * (z_top + z_bot), 0.5 * (z_top - z_bot)
    x0 = x_wall(z_mid)
    t = np.linspace(np.pi / 2, -np.pi / 2, n)
    c, s = np.cos(t), np.sin(t)
    x = x0 + reach * np.sign(c) * np.abs(c) ** (2.0 / squareness)
    z = z_mid + half * np.sign(s) * np.abs(s) ** (2.0 / squareness)
    x[0], x[-1] = x_wall(z_top) - bury, x_wall(z_bot) - bury
    return np.column_stack([sign * x, np.zeros(n), z])


def domed_lid(r_lid, z_seat, dome, rim_h, knob_r, knob_h, knob_style):
    """A domed lid from z_seat (3 mm below the body's top: no coplanar faces) with a knob on its
    crown (``knob_style`` "mushroom", "round" or "ball"); returns (lid, knob top height)."""
    prof = [(0.0, z_seat), (r_lid, z_seat), (r_lid, z_seat + 0.003 + rim_h)]
    for t in np.linspace(0.0, 1.0, 6)[1:]:
        prof.append((r_lid * (1.0 - t), z_seat + 0.003 + rim_h + dome * np.sin(0.5 * np.pi * t)))
    lid = solids.revolve(prof)
    z_crown = z_seat + 0.003 + rim_h + dome
    if knob_style == "mushroom":
        neck_r = 0.55 * knob_r
        knob = solids.revolve([(0.0, z_crown - 0.004), (neck_r, z_crown - 0.004), (neck_r, z_crown + 0.55 * knob_h),
                               (knob_r, z_crown + 0.65 * knob_h), (knob_r, z_crown + 0.9 * knob_h),
                               (0.8 * knob_r, z_crown + knob_h), (0.0, z_crown + knob_h)], 24)
    elif knob_style == "ball":
        knob = sphere((0.0, 0.0, z_crown + knob_h - knob_r), knob_r, 24) + solids.cylinder_between(
            (0.0, 0.0, z_crown - 0.004), (0.0, 0.0, z_crown + knob_h - knob_r), 0.55 * knob_r)
    else:                                           # a round-topped cylinder knob
        knob = solids.revolve([(0.0, z_crown - 0.004), (knob_r, z_crown - 0.004), (knob_r, z_crown + 0.7 * knob_h),
                               (0.7 * knob_r, z_crown + 0.95 * knob_h), (0.0, z_crown + knob_h)], 24)
    return lid + knob, z_crown + knob_h


def spout_path(wall: Callable[[float], float], z0: float, length: float, angle: float, r0: float, r1: float,
               bend: float = 0.0, n: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """Centreline and radii of a tapered spout on the -x side: its root buried in the wall at
    height z0, rising at ``angle`` (rad above horizontal) for ``length``, bowed by ``bend``
    (a fraction of the length; + bows it down, - up)."""
    base = np.array([-(wall(z0) - 1.2 * r0), 0.0, z0])
    out = np.array([-(wall(z0) + 0.3 * r0), 0.0, z0 + 0.2 * r0])
    direction = np.array([-np.cos(angle), 0.0, np.sin(angle)])
    normal = np.array([-np.sin(angle), 0.0, -np.cos(angle)])
    t = np.linspace(0.0, 1.0, n)
    path = out + np.outer(t, direction) * length + np.outer(bend * length * np.sin(np.pi * t), normal)
    return np.vstack([base, path]), np.concatenate([[r0], r0 + (r1 - r0) * t])


def profile_radius(profile: Sequence[Sequence[float]]) -> Callable[[float], float]:
    """r(z) of an outer (radius, z) profile that rises monotonically in z (linear in between)."""
    pts = np.asarray(profile, dtype=np.float64)
    keep = np.concatenate([[True], np.diff(pts[:, 1]) > 1e-9])
    pts = pts[keep]
    return lambda z: float(np.interp(z, pts[:, 1], pts[:, 0]))


def union(pieces: Sequence[m3.Manifold]) -> m3.Manifold:
    return m3.Manifold.batch_boolean(list(pieces), m3.OpType.Add)


def wedge(half_angle_deg: float, direction_deg: float, radius: float, z0: float, z1: float) -> m3.Manifold:
    """A pie slice of ``radius`` about +z between heights z0 and z1, centred on the azimuth
    ``direction_deg`` (from +x towards +y), opening +-half_angle_deg."""
    a = np.radians(np.linspace(direction_deg - half_angle_deg, direction_deg + half_angle_deg, 9))
    pts = [(0.0, 0.0)] + [(radius * np.cos(t), radius * np.sin(t)) for t in a]
    return solids.slab(solids.polygon(pts), z0, z1 - z0)


def open_shell_profile(outer: Sequence[Sequence[float]], wall: float, floor: float) -> np.ndarray:
    """Closed (radius, z) polygon of an open vessel whose base is ``floor`` thick and whose wall
    is ``wall`` thick, for an outer profile from the axis (outer[0], z = 0) along the base and
    up the wall to the rim (outer[-1]); unlike solids.shell_profile the floor may be thicker
    than the foot's rounding is tall (a tumbler's heavy base): the inner floor is flat at
    z = floor and meets the wall's mitred inner offset where that crosses it."""
    pts = np.asarray(outer, dtype=np.float64)
    rim_z = pts[-1, 1]
    wall_pts = pts[1:]
    d = np.diff(wall_pts, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    n = np.column_stack([-d[:, 1], d[:, 0]])                  # inward (towards the axis) normals
    normals = np.vstack([n[:1], n[:-1] + n[1:], n[-1:]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    seg_n = np.vstack([n[:1], n])                             # a normal of a segment meeting each vertex
    inner = wall_pts + wall * normals / np.clip((normals * seg_n).sum(1), 0.3, None)[:, None]
    # the inner polyline from the floor up to the rim height
    above = np.flatnonzero(inner[:, 1] > floor + 1e-4)
    k = int(above[0])
    if k == 0:
        raise ValueError("the floor is below the wall's inner offset at the foot")
    a, b = inner[k - 1], inner[k]
    at_floor = a + (b - a) * (floor - a[1]) / (b[1] - a[1])
    keep = inner[k:]
    keep = keep[keep[:, 1] < rim_z - 1e-4]
    a, b = (keep[-2], keep[-1]) if len(keep) >= 2 else (at_floor, keep[-1])
    at_rim = b + (b - a) * (rim_z - b[1]) / (b[1] - a[1])
    inner_line = np.vstack([[0.0, floor], at_floor, keep, at_rim])
    return np.vstack([pts, inner_line[::-1]])


def swept_bar_xz(points: Sequence[Sequence[float]], across: float, height: float,
                 segments: int = 12) -> m3.Manifold:
    """A bar of rounded-rectangle section swept along a path in the y = 0 plane: ``across`` wide
    along y (what a hand's fingers close on) and ``height`` in the path's plane. Flat sides
    give finger pads a face to press on, as the flattened grip of a kettle's handle does.

    Thin slices of the section stand across the path at each point; the hull of each
    neighbouring pair is one segment, so bends are smooth.
    """
    pts = np.asarray(points, dtype=np.float64)
    tangents = np.gradient(pts, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    section = solids.rounded_rect(across, height, 0.45 * min(across, height), segments)
    slab = m3.Manifold.extrude(section, 1e-4).translate((0.0, 0.0, -5e-5))
    slices = []
    for p, t in zip(pts, tangents):
        n = np.array([-t[2], 0.0, t[0]])
        n /= np.linalg.norm(n)
        frame = np.column_stack([[0.0, 1.0, 0.0], n, np.cross([0.0, 1.0, 0.0], n), p])
        slices.append(slab.transform(frame))
    caps = [m3.Manifold.batch_hull([slices[0], slices[0].translate(tuple(-0.3 * height * tangents[0]))]),
            m3.Manifold.batch_hull([slices[-1], slices[-1].translate(tuple(0.3 * height * tangents[-1]))])]
    return union([m3.Manifold.batch_hull([a, b]) for a, b in zip(slices[:-1], slices[1:])] + caps)
