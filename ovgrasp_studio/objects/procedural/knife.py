"""Knife lying on its side: a rounded handle along -x and a pointed blade along +x."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    h_len = uniform(rng, 0.09, 0.13)
    h_w = uniform(rng, 0.016, 0.024)
    h_t = uniform(rng, 0.012, 0.02)
    b_len = uniform(rng, 0.09, 0.20)
    b_h = uniform(rng, 0.018, 0.04)
    b_t = uniform(rng, 0.0015, 0.0025)
    belly = uniform(rng, 0.3, 0.6)                  # how far back the edge starts curving up

    zc = h_t / 2
    handle = solids.prism_between(solids.rounded_rect(h_w, h_t, 0.45 * min(h_w, h_t)),
                                  (-h_len, 0, zc), (0.0, 0, zc), up=(0, 0, 1))
    # Outline in the xy plane: tang buried in the handle, straight spine at +y, curved edge.
    spine_y = b_h / 2
    edge_y = -b_h / 2
    tip = (b_len, spine_y - 0.15 * b_h)
    edge = []
    for t in np.linspace(0.0, 1.0, 10):
        x = belly * b_len + t * (tip[0] - belly * b_len)
        edge.append((x, edge_y + (tip[1] - edge_y) * t ** 2))
    tang = 0.3 * h_w
    outline = solids.polygon(
        [(-0.03, -tang / 2), (-0.002, -tang / 2), (0.0, edge_y), *edge, (0.8 * b_len, spine_y), (0.0, spine_y),
         (-0.002, tang / 2), (-0.03, tang / 2)]
    )
    # The blade sits in the handle's mid-plane, as a knife lying on its side does.
    blade = solids.slab(outline, zc - b_t / 2, b_t)
    return Built(
        parts=[("handle", handle), ("blade", blade)],
        dims={"handle_length": h_len, "handle_width": h_w, "handle_thickness": h_t,
              "blade_length": b_len, "blade_height": b_h, "blade_thickness": b_t},
    )


SPEC = CategorySpec(
    name="knife", display_name="knife", parts=("handle", "blade"),
    density=2500.0, friction=0.8, build=build,     # steel blade, plastic handle, averaged
    description="kitchen knife",
)
