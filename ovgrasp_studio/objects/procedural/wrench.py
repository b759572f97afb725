"""Wrench lying flat: a flat steel handle along x with a working end at each side.

The +x end is always an open-end head (a C-shaped jaw turned 15 deg to the handle). The -x
end is either a ring (box end: a combination wrench) or a second, smaller open end (a double
open-end wrench). Both working ends are the part "jaw"; the heads are thicker than the handle,
so the wrench rests on them and the handle floats ~1 mm above the table.
Sizes: 12-26 cm long for 8-22 mm openings (length ~13x the opening), handle 4-7 mm thick
(DIN 3113 combination wrenches; e.g. Gedore/Stahlwille catalogue dimensions).
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def _open_head(center, radius: float, opening: float, angle_deg: float, thickness: float, z0: float):
    """(head solid, slot solid): a disc with a slot of width ``opening`` running out along angle_deg."""
    c = np.asarray(center, np.float64)
    d = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))])
    n = np.array([-d[1], d[0]])
    back = 0.3 * opening                    # the slot's inner end lies past the centre (a hex half)
    far = 2.5 * radius
    h = opening / 2
    slot_pts = [c - back * d - 0.5 * h * n, c - back * d + 0.5 * h * n, c - 0.1 * opening * d + h * n,
                c + far * d + 1.15 * h * n, c + far * d - 1.15 * h * n, c - 0.1 * opening * d - h * n]
    slot = solids.polygon(slot_pts)
    disc = m3.CrossSection.circle(radius, 48).translate(tuple(c))
    head = solids.slab(disc - slot, z0, thickness)
    # cut out of the handle 0.5 mm wider than the slot, so the cut faces lie inside the head,
    # never on the slot's walls (coincident faces make CoACD abort)
    slot_prism = solids.slab(slot.offset(0.0005, m3.JoinType.Miter), z0 - 0.01, thickness + 0.02)
    return head, slot_prism


def build(rng: np.random.Generator) -> Built:
    length = uniform(rng, 0.12, 0.26)
    opening = float(np.clip(length * uniform(rng, 0.065, 0.085), 0.008, 0.022))   # nut size across flats
    t_handle = float(np.clip(opening * uniform(rng, 0.3, 0.38) + 0.001, 0.004, 0.007))
    t_head = t_handle * uniform(rng, 1.25, 1.5)
    w_mid = opening * uniform(rng, 0.85, 1.05) + 0.003
    r_open = opening * uniform(rng, 1.05, 1.2)
    ring_style = rng.random() < 0.6            # combination wrench, else double open-end
    angle = 15.0 * (1 if rng.random() < 0.5 else -1)

    zc = t_head / 2
    x_open = length / 2 - r_open
    head_a, slot_a = _open_head((x_open, 0.0), r_open, opening, angle, t_head, 0.0)
    if ring_style:
        r_ring_in = 0.58 * opening             # a 12-point box end fits the nut's corners
        r_ring = r_ring_in + opening * uniform(rng, 0.35, 0.45) + 0.002
        x_back = -length / 2 + r_ring
        ring = m3.CrossSection.circle(r_ring, 48) - m3.CrossSection.circle(r_ring_in, 32)
        head_b = solids.slab(ring.translate((x_back, 0.0)), 0.0, t_head)
        cut_b = solids.cylinder_between((x_back, 0, -0.01), (x_back, 0, t_head + 0.01), r_ring_in + 0.0005, segments=32)
        opening_b = 0.0
    else:
        opening_b = max(0.007, opening - uniform(rng, 0.001, 0.003))
        r_b = opening_b * uniform(rng, 1.05, 1.2)
        x_back = -length / 2 + r_b
        head_b, cut_b = _open_head((x_back, 0.0), r_b, opening_b, 180.0 - angle, t_head, 0.0)
    # Handle: a flat bar between the head centres, widening towards the heads; the slots and the
    # ring's hole are cut out of it so it never fills them.
    w_end = w_mid * uniform(rng, 1.1, 1.3)
    outline = solids.polygon([(x_back, -w_end / 2), (0.0, -w_mid / 2), (x_open, -w_end / 2),
                              (x_open, w_end / 2), (0.0, w_mid / 2), (x_back, w_end / 2)])
    handle = solids.slab(outline, zc - t_handle / 2, t_handle) - slot_a - cut_b
    return Built(
        parts=[("handle", handle), ("jaw", head_a), ("jaw", head_b)],
        dims={"length": length, "opening": opening, "second_opening": opening_b, "handle_width": w_mid,
              "handle_thickness": t_handle, "head_thickness": t_head, "head_diameter": 2 * r_open,
              "ring_end": float(ring_style)},
        anchors={"jaw_center": (x_open, 0.0, zc), "back_center": (x_back, 0.0, zc)},
    )


SPEC = CategorySpec(
    name="wrench", display_name="wrench", parts=("handle", "jaw"),
    density=7850.0, friction=0.6, build=build,     # chrome-vanadium steel, bare metal
    description="combination or double open-end wrench lying flat",
)
