"""Scissors lying flat: two thin crossed blades on a pivot and two ring handles."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def _rotate(solid, degrees: float):
    return solid.rotate((0.0, 0.0, degrees))


def build(rng: np.random.Generator) -> Built:
    b_len = uniform(rng, 0.07, 0.11)
    b_w = uniform(rng, 0.012, 0.018)
    b_t = uniform(rng, 0.0015, 0.0025)
    opening = uniform(rng, 2.0, 12.0)               # degrees between the blades
    ring_out = uniform(rng, 0.014, 0.019)
    ring_in = ring_out - uniform(rng, 0.004, 0.006)
    ring_t = uniform(rng, 0.005, 0.008)
    reach = uniform(rng, 0.035, 0.05)               # pivot -> ring centre, along -x

    parts = []
    for side in (+1, -1):
        # Blade in its own frame along +x, edge on the inside; rotated open by half the angle.
        blade = solids.polygon([(-0.012, -b_w / 2), (b_len, -0.001), (b_len, 0.0008), (-0.012, b_w / 2)])
        z0 = 0.0 if side > 0 else 0.9 * b_t          # the second blade lies on the first, overlapping
        parts.append(("blades", _rotate(solids.slab(blade, z0, b_t), side * opening / 2)))
        ring_c = np.array([-reach, side * (ring_out + 0.001)])   # rings side by side, 2 mm apart
        ring = (solids.m3.CrossSection.circle(ring_out, 32) - solids.m3.CrossSection.circle(ring_in, 32)).translate(tuple(ring_c))
        shank = solids.m3.CrossSection.hull(
            solids.m3.CrossSection.circle(0.004, 16).translate((-0.008, 0.0))
            + solids.m3.CrossSection.circle(0.003, 16).translate(tuple(ring_c + np.array([ring_out * 0.7, -side * 0.3 * ring_out])))
        )
        # Each handle turns with the blade on the far side of the pivot (that is how scissors work).
        handle = solids.slab(ring + shank, 0.0, ring_t)
        parts.append(("handles", _rotate(handle, -side * opening / 2)))
    pivot = solids.cylinder_between((0, 0, -0.0005), (0, 0, 1.9 * b_t + 0.0012), 0.0035, segments=16)
    parts.append(("blades", pivot))
    return Built(
        parts=parts,
        dims={"blade_length": b_len, "blade_width": b_w, "ring_outer_diameter": 2 * ring_out,
              "ring_inner_diameter": 2 * ring_in, "handle_thickness": ring_t, "opening_deg": opening},
    )


SPEC = CategorySpec(
    name="scissors", display_name="scissors", parts=("handles", "blades"),
    density=4000.0, friction=0.8, build=build,     # steel blades, plastic handles, averaged
    description="scissors",
)
