"""Teapot: a round ceramic body on a foot, a lid with a knob, a side loop handle (+x) and a
curved spout (-x) rising from the lower body to about the lid's height.

The body is solid (the lid closes it); the density is set so the mass is an empty ceramic
teapot's, 0.4-1.1 kg. Sizes from typical 0.5-1.2 L teapots: 11-16 cm across, 9-13 cm tall
to the lid, handles 1.1-1.6 cm thick with a hole a 2 cm finger passes through (2.4-3.2 cm
from the wall to the grip, 4.5 cm or more tall), spouts 6.5-11.5 cm long.

Graspable: the handle, the lid (by its knob), the spout. The body is 11-16 cm across and
round: it has no antipodal grasp within a Panda hand's 8 cm.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural._vessel import domed_lid, loop_path_xz, profile_radius, spout_path, tube_path
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform

UNGRASPABLE_PARTS = ("body",)


def _body_profile(r_max, r_foot, r_top, height, squareness):
    """A superellipse bulge from the foot (radius r_foot at z = 0) to the opening (r_top at height)."""
    e = 2.0 / squareness

    def rz(phi):
        c, s = np.cos(phi), np.sin(phi)
        return r_max * abs(c) ** e, np.sign(s) * abs(s) ** e

    phi_bot = -np.arccos((r_foot / r_max) ** (1.0 / e))
    phi_top = np.arccos((r_top / r_max) ** (1.0 / e))
    b = height / (rz(phi_top)[1] - rz(phi_bot)[1])
    z_c = -b * rz(phi_bot)[1]
    prof = [(0.0, 0.0), (r_foot - 0.003, 0.0), (r_foot, 0.003)]
    for phi in np.linspace(phi_bot, phi_top, 14)[1:]:
        r, s = rz(phi)
        prof.append((r, max(0.004, z_c + b * s)))
    prof.append((0.0, height))
    return prof


def build(rng: np.random.Generator) -> Built:
    r_max = uniform(rng, 0.055, 0.08)
    height = uniform(rng, 0.09, 0.13)
    r_foot = r_max * uniform(rng, 0.6, 0.75)
    r_top = r_max * uniform(rng, 0.42, 0.55)
    squareness = uniform(rng, 2.0, 3.2)            # 2: a round belly, 3: straighter sides
    outer = _body_profile(r_max, r_foot, r_top, height, squareness)
    body = solids.revolve(outer)
    wall = profile_radius(outer[1:-1])

    knob_r = uniform(rng, 0.01, 0.014)
    lid, z_knob_top = domed_lid(r_top + uniform(rng, 0.002, 0.004), height - 0.003, uniform(rng, 0.008, 0.018),
                                uniform(rng, 0.003, 0.005), knob_r, uniform(rng, 0.02, 0.026),
                                ("ball", "mushroom", "round")[int(rng.integers(3))])

    # Side loop handle on +x: top near the shoulder, bottom on the lower belly.
    r_h = uniform(rng, 0.0055, 0.008)
    z_top = height * uniform(rng, 0.8, 0.9)
    z_bot = z_top - max(height * uniform(rng, 0.5, 0.62), 0.045 + 2 * r_h)   # hole >= 4.5 cm tall
    reach = uniform(rng, 0.024, 0.032) + r_h        # wall at mid-height -> bar inner side >= 2.4 cm
    loop = loop_path_xz(wall, z_top, z_bot, reach, squareness=uniform(rng, 2.0, 3.0), bury=0.005)
    handle = tube_path(loop, r_h)
    z_mid = 0.5 * (z_top + z_bot)

    # Spout on -x from the lower belly, its tip a little above the lid's seat.
    z0 = height * uniform(rng, 0.28, 0.42)
    angle = np.radians(uniform(rng, 48.0, 62.0))
    z_tip = height + uniform(rng, -0.012, 0.008)
    length = (z_tip - z0) / np.sin(angle)
    r0, r1 = uniform(rng, 0.016, 0.021), uniform(rng, 0.006, 0.008)
    path, radii = spout_path(wall, z0, length, angle, r0, r1, bend=uniform(rng, -0.05, 0.12))
    spout = tube_path(path, radii)

    return Built(
        parts=[("body", body), ("handle", handle), ("spout", spout), ("lid", lid)],
        dims={"body_diameter": 2 * r_max, "body_height": height, "knob_diameter": 2 * knob_r,
              "handle_thickness": 2 * r_h, "handle_hole_width": reach - r_h, "handle_hole_height": z_top - z_bot - 2 * r_h,
              "spout_length": length},
        anchors={"handle_grip": (wall(z_mid) + reach, 0.0, z_mid),
                 "handle_hole_center": (wall(z_mid) + 0.5 * (reach - r_h), 0.0, z_mid),
                 "spout_tip": tuple(path[-1]), "knob_top": (0.0, 0.0, z_knob_top)},
    )


SPEC = CategorySpec(
    name="teapot", display_name="teapot", parts=("body", "handle", "spout", "lid"),
    density=500.0, friction=0.8, build=build,      # glazed ceramic, empty: mass of the closed solid
    description="ceramic teapot with a lid, a loop handle and a spout",
)
