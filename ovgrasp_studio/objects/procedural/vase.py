"""Vase: a bulging body on a foot, a narrow neck and a flared rim (lip) with a short collar.

The vase is solid up to a mouth 3-7 cm deep (its lip is a 4-6 mm wall); the density is set so
the mass is a thin-walled ceramic vase's, 0.2-1.15 kg. Sizes from typical flower vases: 15-30 cm
tall, bodies 9-16 cm across, necks 3.6-6 cm across, rims 5-8.5 cm across.

Graspable: the neck across, the rim (across a narrow one, or its wall pinched with a finger in
the mouth). The body is 9-16 cm across and curved: grasped across only where it is under
7.2 cm (low on the foot of a slim vase); a Panda cannot hold it in general.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform

UNGRASPABLE_PARTS = ("body",)


def build(rng: np.random.Generator) -> Built:
    height = uniform(rng, 0.15, 0.30)
    r_body = uniform(rng, 0.045, 0.08)
    r_foot = r_body * uniform(rng, 0.55, 0.8)
    r_neck = uniform(rng, 0.018, 0.03)
    r_rim = r_neck + uniform(rng, 0.008, 0.013)
    rim_h = uniform(rng, 0.02, 0.03)                # flare + collar
    neck_h = uniform(rng, 0.04, 0.08)
    widest = uniform(rng, 0.3, 0.6)                  # where the body is widest, as a fraction of its height
    squareness = uniform(rng, 2.0, 3.5)

    z_rim = height - rim_h
    z_neck = z_rim - neck_h
    body_h = z_neck
    prof = [(0.0, 0.0), (r_foot - 0.003, 0.0), (r_foot, 0.003)]
    e = 2.0 / squareness
    for u in np.linspace(0.0, 1.0, 14)[1:]:
        z = 0.003 + u * (body_h - 0.003)
        if u <= widest:
            v = u / widest
            r = r_foot + (r_body - r_foot) * np.sin(0.5 * np.pi * v) ** e
        else:
            v = (u - widest) / (1.0 - widest)       # shoulder: round over into the neck
            r = r_neck + (r_body - r_neck) * max(0.0, 1.0 - v ** squareness) ** (1.0 / squareness)
        prof.append((r, z))
    for u in np.linspace(0.0, 1.0, 5)[1:]:           # the neck waists in a little
        prof.append((r_neck * (1.0 - 0.06 * np.sin(np.pi * u)) + 1e-4 * u, z_neck + u * neck_h))
    collar = uniform(rng, 0.35, 0.6) * rim_h
    for u in np.linspace(0.0, 1.0, 5)[1:]:           # the lip flares out, then a short vertical collar
        prof.append((r_neck + (r_rim - r_neck) * np.sin(0.5 * np.pi * u), z_rim + u * (rim_h - collar)))
    prof += [(r_rim, height), (0.0, height)]
    vase = solids.revolve(prof)
    lip = uniform(rng, 0.004, 0.006)
    depth = uniform(rng, 0.03, 0.07)
    mouth = solids.revolve([(0.0, height - depth), (r_neck - lip - 0.004, height - depth),
                            (r_neck - lip, height - depth + 0.006), (r_neck - lip, z_rim),
                            (r_rim - lip, height - 0.004), (r_rim - lip, height + 0.01), (0.0, height + 0.01)])
    # turned half a revolve step: CoACD 1.0.14 aborts (std::logic_error) on vase/020 built unturned
    vase = (vase - mouth).rotate((0.0, 0.0, 180.0 / solids.REVOLVE_SEGMENTS))
    upper, body = vase.split_by_plane((0.0, 0.0, 1.0), z_neck)
    rim, neck = upper.split_by_plane((0.0, 0.0, 1.0), z_rim)
    return Built(
        parts=[("body", body), ("neck", neck), ("rim", rim)],
        dims={"height": height, "body_diameter": 2 * r_body, "neck_diameter": 2 * r_neck, "rim_diameter": 2 * r_rim,
              "neck_length": neck_h, "mouth_depth": depth},
        anchors={"rim_center": (0.0, 0.0, height), "neck_middle": (0.0, 0.0, z_neck + 0.5 * neck_h)},
    )


SPEC = CategorySpec(
    name="vase", display_name="vase", parts=("body", "neck", "rim"),
    density=400.0, friction=0.8, build=build,      # thin-walled ceramic, hollow: mass of the solid with its mouth
    description="ceramic flower vase with a narrow neck",
)
