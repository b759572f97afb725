"""Box: a rectangular body with a slightly wider lid on top (a shoebox / tea box)."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    overhang = uniform(rng, 0.001, 0.003)
    narrow = uniform(rng, 0.04, 0.075 - 2 * overhang)    # the side a Panda hand (8 cm) closes on
    wide = uniform(rng, max(narrow, 0.06), 0.14)
    height = uniform(rng, 0.05, 0.11)
    lid_t = uniform(rng, 0.012, min(0.022, 0.3 * height))
    sx, sy = (narrow, wide) if rng.random() < 0.5 else (wide, narrow)

    # The body reaches halfway into the lid so no faces of the two are coplanar.
    body = solids.box((sx, sy, height - lid_t / 2), (0, 0, (height - lid_t / 2) / 2))
    lid = solids.box((sx + 2 * overhang, sy + 2 * overhang, lid_t), (0, 0, height - lid_t / 2))
    return Built(
        parts=[("body", body), ("lid", lid)],
        dims={"size_x": sx + 2 * overhang, "size_y": sy + 2 * overhang, "height": height,
              "narrow_side": narrow + 2 * overhang, "lid_thickness": lid_t},
    )


SPEC = CategorySpec(
    name="box", display_name="box", parts=("lid", "body"),
    density=350.0, friction=0.8, build=build,      # cardboard box with light contents
    description="rectangular box with a lid",
)
