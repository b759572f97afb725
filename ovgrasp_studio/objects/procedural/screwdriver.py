"""Screwdriver lying on its side: a faceted handle along +x, a round steel shaft and a tip.

The handle is a rounded hexagonal or octagonal prism (as most real handles are, so they do
not roll) with a chamfered butt and a tapered nose; it lies on one facet. The shaft sticks out
of the nose at the handle's axis height, so it floats above the table. The tip is the working
end of the steel: the last third of it, ending in a flat (slotted) blade or a Phillips cone.
Sizes: handles 8-12 cm x 2.6-3.8 cm, shafts 5-9 mm thick, 8-18 cm out of the handle
(typical 4-8 inch hand screwdrivers, e.g. Wera/Stanley catalogue dimensions).
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.bending import rounded_polygon, section_points
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    h_len = uniform(rng, 0.08, 0.12)
    apothem = uniform(rng, 0.013, 0.019)           # handle 2.6-3.8 cm across the flats
    sides = int(rng.choice([6, 8]))
    corner = uniform(rng, 0.2, 0.4) * apothem
    butt = uniform(rng, 0.006, 0.012)              # chamfered butt length
    nose = uniform(rng, 0.2, 0.3) * h_len          # tapered front of the handle
    nose_scale = uniform(rng, 0.45, 0.65)
    # bigger handles carry thicker, longer blades (a 4-inch driver has an 8 cm handle, an 8-inch one 12 cm)
    r_shaft = float(np.clip(uniform(rng, 0.2, 0.26) * apothem, 0.0025, 0.0045))
    steel_len = uniform(rng, 1.0, 1.5) * h_len     # shaft + tip, out of the handle
    slotted = rng.random() < 0.5

    zc = apothem                                    # the handle lies on a facet: its axis is this high
    section = rounded_polygon(apothem, sides, corner)
    stations = [(0.0, 0.86), (butt, 1.0), (h_len - nose, 1.0), (h_len, nose_scale)]
    handle = m3.Manifold.hull_points(np.vstack([section_points(section, x, s, zc) for x, s in stations]))

    x_out = h_len
    x_end = x_out + steel_len
    tip_len = max(0.025, uniform(rng, 0.33, 0.4) * steel_len)
    x_tip = x_end - tip_len
    flare = min(uniform(rng, 0.012, 0.02), 0.8 * tip_len)   # ground end of the tip
    x_flare = x_end - flare
    rod = solids.cylinder_between((h_len - 0.015, 0, zc), (x_flare + 0.0005, 0, zc), r_shaft)
    start = solids.cylinder_between((x_flare - 0.002, 0, zc), (x_flare - 0.0019, 0, zc), 0.995 * r_shaft)
    if slotted:
        blade_w = uniform(rng, 1.0, 1.35) * 2 * r_shaft
        blade_t = uniform(rng, 0.0012, 0.0016)
        end = solids.box((0.0005, blade_t, blade_w), (x_end - 0.00025, 0.0, zc))   # blade spans z
    else:
        end = solids.cylinder_between((x_end - 0.0005, 0, zc), (x_end, 0, zc), uniform(rng, 0.0006, 0.001))
    steel = rod + m3.Manifold.batch_hull([start, end])
    tip, shaft = steel.split_by_plane((1.0, 0.0, 0.0), x_tip)
    return Built(
        parts=[("handle", handle), ("shaft", shaft), ("tip", tip)],
        dims={"length": x_end, "handle_length": h_len, "handle_width": 2 * apothem, "handle_sides": sides,
              "shaft_diameter": 2 * r_shaft, "shaft_length": steel_len, "tip_length": tip_len,
              "slotted": float(slotted)},
        anchors={"tip_end": (x_end, 0.0, zc)},
    )


SPEC = CategorySpec(
    name="screwdriver", display_name="screwdriver", parts=("handle", "shaft", "tip"),
    density=1400.0, friction=0.8, build=build,     # acetate handle and steel shaft, averaged: 60-180 g
    description="screwdriver (slotted or Phillips) lying on its side",
)
