"""Flashlight lying on its side: a round barrel (body), a wider faceted head, a tail cap.

Most real flashlights have an anti-roll head (hexagonal or octagonal); lying down, one of its
facets and the rim of the tail cap touch the table, so the torch rests tilted by a few
degrees. The object is built with its axis along x, then turned about y into that pose.
Style: 6 or 8 facets; a tail cap with a protruding switch button or a flat one.
Sizes: 12-25 cm long, barrels 2.2-3.5 cm across, heads 3.2-5.6 cm across the flats
(AA/18650/C-cell torches, e.g. Maglite/Fenix catalogue dimensions).
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.bending import loft_x, rounded_polygon
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def _rest_angle(head: m3.Manifold, tail: m3.Manifold) -> float:
    """Angle (rad) about +y that brings the lowest points of head and tail to the same height."""
    vh = np.asarray(head.to_mesh().vert_properties)[:, :3]
    vt = np.asarray(tail.to_mesh().vert_properties)[:, :3]

    def gap(theta: float) -> float:           # tail's lowest z minus head's lowest z after turning
        c, s = np.cos(theta), np.sin(theta)
        return float((-vt[:, 0] * s + vt[:, 2] * c).min() - (-vh[:, 0] * s + vh[:, 2] * c).min())

    lo, hi = -0.3, 0.3                         # gap(lo) < 0 < gap(hi) for a head at +x
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def build(rng: np.random.Generator) -> Built:
    length = uniform(rng, 0.12, 0.25)
    r_body = uniform(rng, 0.011, 0.0175)
    sides = int(rng.choice([6, 8]))
    apothem = float(min(0.028, r_body * uniform(rng, 1.25, 1.6) + 0.002))
    head_len = uniform(rng, 0.03, 0.06)
    taper = head_len * uniform(rng, 0.3, 0.5)
    r_tail = r_body * uniform(rng, 1.0, 1.1) + 0.0008
    tail_len = uniform(rng, 0.015, 0.03)
    button = rng.random() < 0.5

    x_tail, x_end = -length / 2, length / 2
    x_head = x_end - head_len
    bezel = rounded_polygon(apothem, sides, 0.15 * apothem)
    head = loft_x([(x_head, m3.CrossSection.circle(r_body + 0.0005, 32)), (x_head + taper, bezel), (x_end, bezel)])
    lens = solids.cylinder_between((x_end - 0.002, 0, 0), (x_end + 0.01, 0, 0), apothem - 0.003, segments=32)
    head = head - lens
    x_cap = x_tail + tail_len
    if button:
        x_btn = x_tail
        x_tail = x_tail + uniform(rng, 0.003, 0.005)
        x_cap = x_tail + tail_len
    tail = loft_x([(x_tail, m3.CrossSection.circle(r_tail - 0.0015, 32)), (x_tail + 0.0015, m3.CrossSection.circle(r_tail, 32)),
                   (x_cap, m3.CrossSection.circle(r_tail, 32))])
    if button:
        tail = tail + solids.cylinder_between((x_btn, 0, 0), (x_tail + 0.001, 0, 0), 0.45 * r_body, segments=24)
    body = solids.cylinder_between((x_cap - 0.003, 0, 0), (x_head + 0.003, 0, 0), r_body, segments=32)

    theta = _rest_angle(head, tail)
    turn = np.degrees(theta)
    parts = [(name, s.rotate((0.0, turn, 0.0))) for name, s in (("body", body), ("head", head), ("tail", tail))]
    return Built(
        parts=parts,
        dims={"length": length, "body_diameter": 2 * r_body, "head_width": 2 * apothem, "head_sides": sides,
              "head_length": head_len, "tail_diameter": 2 * r_tail, "tail_length": tail_len,
              "button": float(button), "rest_tilt_deg": abs(turn)},
    )


SPEC = CategorySpec(
    name="flashlight", display_name="flashlight", parts=("body", "head", "tail"),
    density=1100.0, friction=0.7, build=build,     # aluminium tube, cells, a hollow reflector: averaged
    description="flashlight (torch) lying on its side",
)
