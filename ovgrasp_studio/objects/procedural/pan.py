"""Frying pan: a shallow open shell with a long, slightly raised handle along +x."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    r_base = uniform(rng, 0.07, 0.10)
    r_top = r_base + uniform(rng, 0.01, 0.025)
    height = uniform(rng, 0.03, 0.055)
    wall = uniform(rng, 0.003, 0.0045)
    corner = uniform(rng, 0.006, 0.012)            # rounded base edge
    outer = [(0.0, 0.0), (r_base - corner, 0.0)]
    for a in np.linspace(0.0, 1.0, 5)[1:]:
        # blend from horizontal to the wall slope over ``corner``
        outer.append((r_base - corner + corner * np.sin(a * np.pi / 2), corner * (1 - np.cos(a * np.pi / 2))))
    outer.append((r_top, height))
    thickness = [wall] * (len(outer) - 1)
    pan = solids.revolve(solids.shell_profile(outer, thickness))

    length = uniform(rng, 0.15, 0.20)
    width = uniform(rng, 0.022, 0.03)
    thick = uniform(rng, 0.012, 0.02)
    tilt = np.radians(uniform(rng, 5.0, 15.0))
    z0 = 0.65 * height
    x0 = r_base + (r_top - r_base) * 0.65 - 0.004   # root inside the wall; the cavity is cut away
    end = (x0 + length * np.cos(tilt), 0.0, z0 + length * np.sin(tilt))
    handle = solids.prism_between(solids.rounded_rect(width, thick, 0.4 * thick), (x0, 0, z0), end,
                                  up=(-np.sin(tilt), 0, np.cos(tilt)), scale_end=uniform(rng, 0.85, 1.0))
    handle = handle - solids.shell_cavity(outer, thickness)
    return Built(
        parts=[("pan", pan), ("handle", handle)],
        dims={"diameter": 2 * r_top, "height": height, "handle_length": length, "handle_width": width,
              "handle_thickness": thick},
        anchors={"pan_center": (0.0, 0.0, wall)},
    )


SPEC = CategorySpec(
    name="pan", display_name="pan", parts=("handle", "pan"),
    density=2700.0, friction=0.8, build=build,     # aluminium
    description="frying pan",
)
