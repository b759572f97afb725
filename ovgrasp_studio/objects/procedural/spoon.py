"""Spoon lying face-up on the back of its bowl: a half-ellipsoid shell and a flat handle along +x.

The handle leaves the bowl's rim and slopes down to the table, so the spoon rests on the
bottom of the bowl and the end of the handle (as a real spoon does). Style: an oval table
spoon or a round soup spoon bowl. Steel sheet >= 1.6 mm, so the shell simulates.
Sizes: 13-21 cm long, bowls 4.5-7 cm x 2.7-6 cm and 0.9-1.5 cm deep, handles 2.2-3 mm thick
and 1.6-2.8 cm wide at the end (teaspoon to table spoon, EN/ISO cutlery catalogue dimensions).
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.bending import Centreline, bend_xz
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def flat_handle(length: float, w_root: float, w_neck: float, w_end: float, u_neck: float, thickness: float,
                root_back: float = 0.006) -> m3.Manifold:
    """A flat handle outline along +u (from -root_back to length) with a rounded end, extruded
    ``thickness`` centred on z = 0: a neck narrowing to w_neck at u_neck, widening to w_end."""
    r_end = w_end / 2
    neck = solids.polygon([(-root_back, -w_root / 2), (u_neck, -w_neck / 2), (u_neck, w_neck / 2), (-root_back, w_root / 2)])
    blade = m3.CrossSection.hull(
        solids.polygon([(u_neck - 1e-4, -w_neck / 2), (u_neck - 1e-4, w_neck / 2), (u_neck + 1e-3, w_neck / 2),
                        (u_neck + 1e-3, -w_neck / 2)])
        + m3.CrossSection.circle(r_end, 24).translate((length - r_end, 0.0)))
    return solids.slab(neck + blade, -thickness / 2, thickness)


def sloped_line(x0: float, z0: float, length: float, z_end: float) -> Centreline:
    """A straight centreline of arclength ``length`` from (x0, z0) along +x down to height z_end."""
    drop = z0 - z_end
    run = np.sqrt(max(length**2 - drop**2, 1e-12))
    return Centreline([(x0, z0), (x0 + run / 2, z0 - drop / 2), (x0 + run, z_end)])


def build(rng: np.random.Generator) -> Built:
    a = uniform(rng, 0.0225, 0.035)                # bowl half-length
    round_bowl = rng.random() < 0.3                # soup spoon vs oval table spoon
    b = a * (uniform(rng, 0.78, 0.88) if round_bowl else uniform(rng, 0.6, 0.72))
    # depth: soup spoons are deeper; >= 9 mm leaves a Panda's fingertips room to pinch the rim
    c = uniform(rng, 0.011, 0.015) if round_bowl else uniform(rng, 0.009, 0.013)
    t = uniform(rng, 0.0016, 0.0022)
    length = uniform(rng, 0.09, 0.14)
    th = uniform(rng, 0.0022, 0.003)
    w_neck = uniform(rng, 0.006, 0.01)
    w_end = uniform(rng, 0.016, 0.028)

    outer = m3.Manifold.sphere(1.0, 48).scale((a, b, c)).translate((0.0, 0.0, c))
    inner = m3.Manifold.sphere(1.0, 48).scale((a - t, b - t, c - t)).translate((0.0, 0.0, c))
    bowl = (outer - inner).trim_by_plane((0.0, 0.0, -1.0), -c)     # keep z <= c

    x0 = a - 0.004
    z0 = c - th / 2 + 0.0004                        # the handle's top just above the rim plane
    line = sloped_line(x0, z0, length, th / 2 + 0.0002)
    handle = bend_xz(flat_handle(length, 0.8 * w_neck + 0.004, w_neck, w_end, 0.3 * length, th), line)
    # cut with a cavity 0.3 mm larger than the bowl's, so the cut face lies inside the wall
    handle = handle - m3.Manifold.sphere(1.0, 48).scale((a - t + 3e-4, b - t + 3e-4, c - t + 3e-4)).translate((0.0, 0.0, c))
    return Built(
        parts=[("handle", handle), ("bowl", bowl)],
        dims={"length": a + x0 + length, "bowl_length": 2 * a, "bowl_width": 2 * b, "bowl_depth": c,
              "wall": t, "handle_length": length, "handle_thickness": th, "handle_width": w_end,
              "round_bowl": float(round_bowl)},
        anchors={"bowl_center": (0.0, 0.0, t)},
    )


SPEC = CategorySpec(
    name="spoon", display_name="spoon", parts=("handle", "bowl"),
    density=7900.0, friction=0.6, build=build,     # stainless steel
    description="steel spoon lying face-up",
)
