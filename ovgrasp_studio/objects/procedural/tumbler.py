"""Tumbler: a drinking glass without a handle, a thick-bottomed open body with its top band as
the rim; straight, tapered (wider at the top) or barrel-sided.

Sizes from typical 200-450 ml tumblers and highball glasses: 5.6-7 cm across at the foot,
5.7-8 cm at the rim, 8-14 cm tall, walls 2.5-3.5 mm, bases 6-14 mm thick; glass, 0.14-0.32 kg.

Graspable everywhere: the body across its diameter (under 7.2 cm low down), the rim and the
wall pinched between a finger inside and one outside.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural._vessel import open_shell_profile
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    r_base = uniform(rng, 0.028, 0.034)
    r_top = min(0.04, r_base + uniform(rng, 0.0, 0.008))
    height = uniform(rng, 0.08, 0.14)
    wall = uniform(rng, 0.0025, 0.0035)
    floor = uniform(rng, 0.006, 0.014)
    rim_h = uniform(rng, 0.008, 0.012)
    belly = uniform(rng, 0.0, 0.003) if rng.random() < 0.3 else 0.0   # barrel-sided glasses
    edge = uniform(rng, 0.002, 0.005)

    outer = [(0.0, 0.0), (r_base - edge, 0.0), (r_base - 0.3 * edge, 0.3 * edge), (r_base, edge)]
    for t in np.linspace(0.0, 1.0, 7)[1:]:
        outer.append((r_base + (r_top - r_base) * t + belly * np.sin(np.pi * t) + 2e-4 * t * (1 - t),
                      edge + t * (height - edge)))
    glass = solids.revolve(open_shell_profile(outer, wall, floor))
    rim, body = glass.split_by_plane((0.0, 0.0, 1.0), height - rim_h)
    return Built(
        parts=[("body", body), ("rim", rim)],
        dims={"base_diameter": 2 * r_base, "rim_diameter": 2 * r_top, "height": height, "wall": wall,
              "base_thickness": floor},
        anchors={"rim_center": (0.0, 0.0, height)},
    )


SPEC = CategorySpec(
    name="tumbler", display_name="tumbler", parts=("body", "rim"),
    density=2500.0, friction=0.7, build=build,     # soda-lime glass
    description="drinking glass without a handle",
)
