"""Rolling pin lying on the table: a wooden roller along x with a handle at each end.

Style "handled": separate turned handles on an axle (a short collar, a neck, a bulbous grip,
a rounded end) standing off the roller; style "tapered": handles turned from the same piece,
stepping down from the roller's rounded shoulder. The handles are thinner than the roller,
so only the roller touches the table (a 48-gon with a facet down: it rests, as a real pin
does on a level table, until something pushes it).
Sizes: rollers 20-30 cm long and 5-6.5 cm across, handles 7-11 cm long and 2.2-3 cm thick;
36-50 cm overall, 0.35-0.9 kg (maple rolling pins, kitchenware catalogue dimensions).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform

HANDLE_SEGMENTS = 32            # the handles never touch the table: fewer facets than the roller


def _along_x(solid, zc: float):
    """A solid of revolution about +z, turned so its axis runs along +x at height zc with a
    facet (not an edge) of the 48-gon facing down."""
    half_step = 180.0 / solids.REVOLVE_SEGMENTS
    return solid.rotate((0.0, 0.0, half_step)).rotate((0.0, 90.0, 0.0)).translate((0.0, 0.0, zc))


def _handle_profile(z_in: float, z_out: float, r_root: float, h_len: float, keys_r: list[float]) -> list[tuple]:
    """(r, z) profile of one handle: a root of radius r_root from z_in (inside the roller) to
    z_out, then a turned grip of length h_len whose radius passes through keys_r (at s = 0,
    0.55, 0.9 of its length), closed by a rounded end."""
    radius = PchipInterpolator([0.0, 0.55, 0.9], keys_r)
    pts = [(0.0, z_in), (r_root, z_in), (r_root, z_out)]
    pts += [(float(radius(s)), z_out + s * h_len) for s in np.linspace(0.0, 0.9, 7)]
    r_end = keys_r[-1]
    for a in np.linspace(0.0, np.pi / 2, 5)[1:-1]:
        pts.append((r_end * np.cos(a), z_out + 0.9 * h_len + 0.1 * h_len * np.sin(a)))
    pts.append((0.0, z_out + h_len))
    return pts


def build(rng: np.random.Generator) -> Built:
    r_roll = uniform(rng, 0.025, 0.0325)
    l_roll = uniform(rng, 0.20, 0.30)
    edge = uniform(rng, 0.003, 0.008)               # rounded roller edge
    h_len = uniform(rng, 0.07, 0.11)
    r_grip = uniform(rng, 0.011, 0.015)
    handled = rng.random() < 0.6

    # the roller's profile in (r, z), z along the axis from -l/2 to l/2, edges rounded
    corner = [(r_roll - edge + edge * np.sin(a), -l_roll / 2 + edge - edge * np.cos(a)) for a in np.linspace(0, np.pi / 2, 6)]
    prof = [(0.0, -l_roll / 2), *corner, *[(r, -z) for r, z in corner[::-1]], (0.0, l_roll / 2)]
    roller = solids.revolve(prof)

    z_in = l_roll / 2 - 0.01                        # handles start 1 cm inside the roller
    if handled:                                     # an axle collar, then a neck and a bulbous grip
        gap = uniform(rng, 0.004, 0.008)
        r_neck = uniform(rng, 0.7, 0.8) * r_grip
        bulge = uniform(rng, 1.0, 1.12) * r_grip
        pts = _handle_profile(z_in, l_roll / 2 + gap, uniform(rng, 0.006, 0.0075), h_len, [r_neck, bulge, 0.9 * bulge])
    else:                                           # turned from the same piece: a shoulder, then the grip
        shoulder = min(r_roll - edge, 1.3 * r_grip)
        r_neck = uniform(rng, 0.8, 0.9) * r_grip
        pts = _handle_profile(z_in, l_roll / 2 + 0.003, shoulder, h_len, [r_neck, r_grip, 0.95 * r_grip])
        gap = 0.003
    one = solids.revolve(pts, HANDLE_SEGMENTS).rotate((0.0, 0.0, 180.0 / HANDLE_SEGMENTS))
    handles = [one, one.mirror((0.0, 0.0, 1.0))]
    end = l_roll / 2 + gap + h_len

    parts = [("roller", _along_x(roller, r_roll))] + [("handles", _along_x(h, r_roll)) for h in handles]
    return Built(
        parts=parts,
        dims={"length": 2 * end, "roller_length": l_roll, "roller_diameter": 2 * r_roll, "handle_length": h_len,
              "handle_diameter": 2 * r_grip, "handled": float(handled)},
    )


SPEC = CategorySpec(
    name="rolling_pin", display_name="rolling pin", parts=("handles", "roller"),
    density=750.0, friction=0.8, build=build,      # maple
    description="wooden rolling pin with two handles",
)
