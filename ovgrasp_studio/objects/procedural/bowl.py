"""Bowl: an open shell of revolution with a quarter-ellipse wall; the top band is the rim."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    r_top = uniform(rng, 0.06, 0.085)              # 12-17 cm across
    r_base = r_top * uniform(rng, 0.4, 0.6)
    height = uniform(rng, 0.045, 0.08)
    wall = uniform(rng, 0.004, 0.006)              # the rim is a thin wall a Panda can pinch
    rim_h = uniform(rng, 0.008, 0.012)

    # Outer wall: flat base, then a quarter ellipse from horizontal to vertical at the rim.
    phi = np.linspace(0.0, np.pi / 2, 10)[1:]
    outer = [(0.0, 0.0), (r_base, 0.0)] + [
        (r_base + (r_top - r_base) * np.sin(p), height * (1 - np.cos(p))) for p in phi
    ]
    bowl = solids.revolve(solids.shell_profile(outer, [wall] * (len(outer) - 1)))
    rim, body = bowl.split_by_plane((0.0, 0.0, 1.0), height - rim_h)
    return Built(
        parts=[("body", body), ("rim", rim)],
        dims={"diameter": 2 * r_top, "height": height, "wall": wall, "base_diameter": 2 * r_base},
        anchors={"rim_center": (0.0, 0.0, height)},
    )


SPEC = CategorySpec(
    name="bowl", display_name="bowl", parts=("rim", "body"),
    density=2300.0, friction=0.8, build=build,     # ceramic
    description="ceramic bowl",
)
