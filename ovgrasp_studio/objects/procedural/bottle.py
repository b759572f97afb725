"""Bottle: a round body with a curved shoulder, a cylindrical neck and a screw cap."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    r_body = uniform(rng, 0.0275, 0.0375)          # 5.5-7.5 cm diameter: a Panda hand closes on it
    h_body = uniform(rng, 0.12, 0.19)
    h_shoulder = uniform(rng, 0.025, 0.05)
    r_neck = uniform(rng, 0.012, 0.016)
    h_neck = uniform(rng, 0.02, 0.045)
    r_cap = r_neck + uniform(rng, 0.001, 0.0025)
    h_cap = uniform(rng, 0.012, 0.022)
    chamfer = uniform(rng, 0.002, 0.006)
    waist = uniform(rng, 0.0, 0.004) if rng.random() < 0.4 else 0.0   # some bottles have a grip waist

    # Profile: chamfered foot, optional waist, cosine shoulder into the neck.
    prof = [(0.0, 0.0), (r_body - chamfer, 0.0), (r_body, chamfer)]
    for t in np.linspace(0.15, 0.85, 5):
        prof.append((r_body - waist * np.sin(np.pi * t), chamfer + t * (h_body - chamfer)))
    prof.append((r_body, h_body))
    for t in np.linspace(0.0, 1.0, 9)[1:]:
        prof.append((r_neck + (r_body - r_neck) * 0.5 * (1 + np.cos(np.pi * t)), h_body + t * h_shoulder))
    z_neck = h_body + h_shoulder
    z_top = z_neck + h_neck
    prof += [(r_neck, z_top), (0.0, z_top)]
    bottle = solids.revolve(prof)
    neck, body = bottle.split_by_plane((0.0, 0.0, 1.0), z_neck)
    # The cap sleeves over the top 5 mm of the neck, so the union has no coplanar faces.
    cap = solids.cylinder_between((0, 0, z_top - 0.005), (0, 0, z_top - 0.005 + h_cap), r_cap, segments=32)
    return Built(
        parts=[("body", body), ("neck", neck), ("cap", cap)],
        dims={"body_diameter": 2 * r_body, "height": z_top - 0.005 + h_cap, "neck_diameter": 2 * r_neck,
              "cap_diameter": 2 * r_cap, "cap_height": h_cap},
        anchors={"cap_top": (0.0, 0.0, z_top - 0.005 + h_cap)},
    )


SPEC = CategorySpec(
    name="bottle", display_name="bottle", parts=("body", "neck", "cap"),
    density=600.0, friction=0.8, build=build,      # plastic bottle, partly full
    description="plastic bottle with a screw cap",
)
