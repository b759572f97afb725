"""Hex (or octagonal) dumbbell lying on the table: a round grip bar between two faceted weights.

The weights' flat facets rest on the table (the reason hex dumbbells exist: they do not
roll), so the handle floats 1-2.5 cm above it and a hand can close around it. Each instance
is one of the usual ratings, 0.5-3 kg: the head size follows the rating and the head length
is solved so that volume x density gives that mass.
Sizes: 12-23 cm long, heads 4-7 cm across the flats, grips 2.2-3 cm thick and 8.3-10.8 cm
long (neoprene/rubber hex dumbbells, retail catalogue dimensions and masses).
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.bending import loft_x, rounded_polygon
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform

DENSITY = 5500.0                                   # cast iron under a neoprene skin (retail masses / volumes)
RATINGS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)           # kg


def build(rng: np.random.Generator) -> Built:
    mass = float(rng.choice(RATINGS))
    sides = 6 if rng.random() < 0.7 else 8
    across = float(min(0.07, (0.036 + 0.011 * mass) * uniform(rng, 0.96, 1.04)))
    d_grip = uniform(rng, 0.021, 0.024) + 0.002 * mass
    grip = uniform(rng, 0.08, 0.09) + 0.006 * mass
    chamfer = uniform(rng, 0.002, 0.004)

    apothem = across / 2
    zc = apothem                                    # heads lie on a facet
    section = rounded_polygon(apothem, sides, 0.12 * apothem)
    inner = section.scale((1 - chamfer / apothem, 1 - chamfer / apothem))
    area = section.area()
    bar_volume = np.pi * (d_grip / 2) ** 2 * grip
    # head length from the mass: a chamfered prism ~ area x (length - chamfer)
    head_len = max(0.012, ((mass / DENSITY - bar_volume) / 2) / area + chamfer)
    x_in = grip / 2
    heads = []
    for side in (1, -1):
        xs = [x_in, x_in + chamfer, x_in + head_len - chamfer, x_in + head_len]
        secs = [inner, section, section, inner]
        stations = list(zip(xs, secs)) if side > 0 else [(-x, s) for x, s in zip(xs[::-1], secs[::-1])]
        heads.append(loft_x(stations, zc))
    handle = solids.cylinder_between((-x_in - 0.01, 0, zc), (x_in + 0.01, 0, zc), d_grip / 2, segments=24)
    return Built(
        parts=[("handle", handle), ("weights", heads[0]), ("weights", heads[1])],
        dims={"rating_kg": mass, "length": grip + 2 * head_len, "head_across_flats": across, "head_length": head_len,
              "head_sides": sides, "grip_diameter": d_grip, "grip_length": grip},
    )


SPEC = CategorySpec(
    name="dumbbell", display_name="dumbbell", parts=("handle", "weights"),
    density=DENSITY, friction=0.9, build=build,    # neoprene-coated
    description="hex dumbbell, 0.5-3 kg",
)
