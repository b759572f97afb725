"""Hammer lying on its side: a tapered oval handle along +x through a head along y."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    length = uniform(rng, 0.20, 0.30)
    width = uniform(rng, 0.022, 0.030)             # handle 2.2-3 cm thick
    thick = uniform(rng, 0.022, min(0.030, 1.15 * width))
    taper = uniform(rng, 0.75, 0.95)               # narrower towards the head
    head_len = uniform(rng, 0.09, 0.13)
    head_x = uniform(rng, 0.025, 0.035)
    head_z = uniform(rng, max(0.025, thick + 0.002), 0.036)
    round_head = rng.random() < 0.4

    zc = head_z / 2
    handle = solids.prism_between(
        solids.rounded_rect(width, thick, 0.45 * min(width, thick)),
        (0.0, 0.0, zc), (length, 0.0, zc), up=(0, 0, 1), scale_end=taper,
    )
    if round_head:
        # Radius >= half the handle's thickness + 1 mm, centre 0.6 r short of the handle's end:
        # the tapered end then lies inside the cylinder, not poking through its side.
        r = max(head_x, head_z) / 2
        x_head = length - 0.6 * r
        head = solids.cylinder_between((x_head, -head_len / 2, zc), (x_head, head_len / 2, zc), r, segments=24)
    else:
        x_head = length - head_x / 2 + 0.004        # the handle ends 4 mm inside the head
        head = solids.box((head_x, head_len, head_z), (x_head, 0.0, zc))
    return Built(
        parts=[("handle", handle), ("head", head)],
        dims={"length": length + 0.004 if not round_head else x_head + r, "handle_width": width, "handle_thickness": thick,
              "head_length": head_len, "head_width": head_x, "head_height": head_z},
    )


SPEC = CategorySpec(
    name="hammer", display_name="hammer", parts=("handle", "head"),
    density=1500.0, friction=0.9, build=build,     # steel head on a wooden handle, averaged
    description="claw-less hammer lying on its side",
)
