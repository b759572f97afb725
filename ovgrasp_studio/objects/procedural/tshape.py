"""T-shaped part lying flat: a stem along +x ending in a crossbar along y."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    stem_len = uniform(rng, 0.08, 0.14)
    stem_w = uniform(rng, 0.02, 0.03)
    bar_len = uniform(rng, 0.10, 0.16)
    bar_w = uniform(rng, 0.02, 0.03)
    thick = uniform(rng, 0.02, 0.03)
    # The stem is a little thinner than the bar and ends inside it: no coplanar faces.
    stem_t = thick * uniform(rng, 0.8, 0.95)
    round_stem = rng.random() < 0.3
    zc = thick / 2
    stem_end = stem_len + bar_w / 2
    if round_stem:
        stem = solids.cylinder_between((0, 0, zc), (stem_end, 0, zc), min(stem_w, stem_t) / 2, segments=24)
    else:
        stem = solids.box((stem_end, stem_w, stem_t), (stem_end / 2, 0, zc))
    bar = solids.box((bar_w, bar_len, thick), (stem_len + bar_w / 2, 0, zc))
    return Built(
        parts=[("stem", stem), ("bar", bar)],
        dims={"stem_length": stem_len, "stem_width": stem_w if not round_stem else min(stem_w, stem_t),
              "bar_length": bar_len, "bar_width": bar_w, "thickness": thick},
    )


SPEC = CategorySpec(
    name="tshape", display_name="T-shaped part", parts=("stem", "bar"),
    density=1200.0, friction=0.9, build=build,     # machined plastic (POM/nylon)
    description="industrial T-shaped part",
)
