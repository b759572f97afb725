"""Spatula lying flat: an oval handle along -x and a thin blade with a neck along +x."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    h_len = uniform(rng, 0.12, 0.18)
    h_w = uniform(rng, 0.016, 0.024)
    h_t = uniform(rng, 0.012, 0.018)
    b_len = uniform(rng, 0.07, 0.10)
    b_w = uniform(rng, 0.055, 0.085)
    b_t = uniform(rng, 0.002, 0.004)
    neck = uniform(rng, 0.02, 0.04)
    corner = uniform(rng, 0.005, 0.015)

    zc = h_t / 2
    handle = solids.prism_between(solids.ellipse(h_w, h_t), (-h_len, 0, zc), (0.0, 0, zc), up=(0, 0, 1))
    # Blade outline: a neck from inside the handle (x < 0) flaring into a rounded plate.
    n_w = 0.8 * h_w
    neck_shape = solids.polygon([(-0.015, -n_w / 2), (neck, -n_w / 2), (neck + 0.015, -b_w / 3),
                                 (neck + 0.015, b_w / 3), (neck, n_w / 2), (-0.015, n_w / 2)])
    plate = solids.rounded_rect(b_len, b_w, corner, segments=24).translate((neck + 0.01 + b_len / 2, 0.0))
    outline = neck_shape + plate
    # The blade lies 1 mm above the handle's lowest line, so nothing is coplanar or tangent.
    blade = solids.slab(outline, 0.001, b_t)
    return Built(
        parts=[("handle", handle), ("blade", blade)],
        dims={"handle_length": h_len, "handle_width": h_w, "handle_thickness": h_t,
              "blade_length": b_len, "blade_width": b_w, "blade_thickness": b_t},
    )


SPEC = CategorySpec(
    name="spatula", display_name="spatula", parts=("handle", "blade"),
    density=1200.0, friction=0.9, build=build,     # nylon kitchen spatula
    description="kitchen spatula",
)
