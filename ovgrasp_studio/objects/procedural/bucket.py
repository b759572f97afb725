"""Bucket: an open tapered body with two lugs under the rim, a rim (the top band and its rolled
bead), and a bail handle: a 7-8.4 mm wire arching over the top from lug to lug, with a round
plastic grip at its crown. The bail is modelled standing upright and fixed to the lugs (a real
one pivots and may lie on the rim).

Sizes from typical 3-10 L plastic buckets: 19-28 cm across the top, 15-25 cm tall, walls
2.5-3.5 mm, grips 2.4-3 cm thick and 8-11 cm long; HDPE, 0.35-0.8 kg.

Graspable everywhere: the handle (its grip, or the wire); the rim and the wall (body) pinched
between a finger inside and one outside.
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural._vessel import tube_path, union
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    r_top = uniform(rng, 0.095, 0.14)
    r_bot = r_top * uniform(rng, 0.75, 0.88)
    height = uniform(rng, 0.15, 0.25)
    wall = uniform(rng, 0.0025, 0.0035)
    floor = uniform(rng, 0.003, 0.004)
    rim_h = uniform(rng, 0.012, 0.018)
    bead = uniform(rng, 0.003, 0.005)               # the rolled lip stands this far out of the wall
    corner = uniform(rng, 0.005, 0.012)

    outer = [(0.0, 0.0), (r_bot - corner, 0.0)]
    for a in np.linspace(0.0, 1.0, 4)[1:]:
        outer.append((r_bot - corner + corner * np.sin(a * np.pi / 2), corner * (1 - np.cos(a * np.pi / 2))))
    outer.append((r_top, height))
    thickness = [floor] + [wall] * (len(outer) - 2)
    shell = solids.revolve(solids.shell_profile(outer, thickness))
    cavity = solids.shell_cavity(outer, thickness)
    rim_band, body = shell.split_by_plane((0.0, 0.0, 1.0), height - rim_h)

    def radius(z: float) -> float:
        return r_bot + (r_top - r_bot) * z / height

    # Rolled lip: a rounded ring outside the top of the wall, sleeved half a wall into it.
    lip_h = uniform(rng, 0.007, 0.011)
    z_lip = height - 0.5 * lip_h - 0.001
    lip_section = solids.rounded_rect(bead + 0.5 * wall, lip_h, 0.45 * min(bead + 0.5 * wall, lip_h)).translate(
        (radius(z_lip) - 0.25 * wall + 0.5 * (bead + 0.5 * wall), z_lip))
    lip = m3.Manifold.revolve(lip_section, solids.REVOLVE_SEGMENTS)
    rim = rim_band + (lip - cavity)

    # Lugs on +-y under the rim band, and the bail between them in the x = 0 plane.
    r_wire = uniform(rng, 0.0035, 0.0042)
    z_lug = height - rim_h - uniform(rng, 0.012, 0.02)
    r_bail = radius(height) + bead + r_wire + uniform(rng, 0.003, 0.006)   # clears the lip
    lug_w, lug_h = uniform(rng, 0.016, 0.022), uniform(rng, 0.02, 0.026)
    lug_out = r_bail + r_wire + uniform(rng, 0.002, 0.004) - radius(z_lug)
    lugs = []
    for sign in (1.0, -1.0):
        lug = solids.box((lug_w, lug_out + 0.004, lug_h), (0.0, sign * (radius(z_lug) + 0.5 * lug_out - 0.002), z_lug))
        lugs.append(lug)
    body = body + (union(lugs) - cavity)

    rise = r_bail * uniform(rng, 0.75, 1.0)         # crown height above the lugs
    squareness = uniform(rng, 2.6, 3.4)             # a flat-topped arch, so the straight grip fits on it
    t = np.linspace(0.0, np.pi, 21)
    c, s = np.cos(t), np.sin(t)
    y = r_bail * np.sign(c) * np.abs(c) ** (2.0 / squareness)
    z = z_lug + rise * np.abs(s) ** (2.0 / squareness)
    path = np.column_stack([np.zeros_like(y), y, z])
    wire = tube_path(path, r_wire, segments=12)
    for sign in (1.0, -1.0):                        # the wire's ends hook into the lugs
        wire = wire + solids.cylinder_between((0.0, sign * r_bail, z_lug), (0.0, sign * (radius(z_lug) + 0.001), z_lug),
                                              r_wire, segments=12)
    r_grip = uniform(rng, 0.012, 0.015)
    grip_len = uniform(rng, 0.08, 0.11)
    z_crown = z_lug + rise
    grip = solids.cylinder_between((0.0, -grip_len / 2, z_crown), (0.0, grip_len / 2, z_crown), r_grip, segments=20)
    handle = wire + grip

    return Built(
        parts=[("body", body), ("handle", handle), ("rim", rim)],
        dims={"top_diameter": 2 * r_top, "bottom_diameter": 2 * r_bot, "height": height, "wall": wall,
              "wire_diameter": 2 * r_wire, "grip_diameter": 2 * r_grip, "grip_length": grip_len,
              "bail_height": z_crown + r_grip},
        anchors={"handle_grip": (0.0, 0.0, z_crown), "rim_center": (0.0, 0.0, height)},
    )


SPEC = CategorySpec(
    name="bucket", display_name="bucket", parts=("body", "handle", "rim"),
    density=950.0, friction=0.8, build=build,      # HDPE (the steel bail is averaged in)
    description="plastic bucket with a bail handle",
)
