"""Kettle: a closed body, a lid (its knob is part of it), a spout on -x and a handle.

Two styles: a stovetop kettle (squat body narrowing to the lid, a long curved spout from the
lower body, a handle arching over the lid from front to back) and an electric jug kettle
(tall, nearly straight body, a short spout at the top, a tall loop handle on +x whose hole
passes a 2 cm finger). The body is solid (the lid closes it); the density is set so the
mass is an empty kettle's, 0.5-0.95 kg.

Sizes from typical products: 1-1.7 L stovetop kettles are 15-19 cm across and 11-15 cm tall
at the lid, electric ones 12.5-15 cm across and 16-20 cm tall; handles flattened grips 1.6-2.2
cm across and 2.2-3 cm deep.

Graspable: the handle, the spout (a 1.5-3.8 cm tube), and on electric kettles the lid by its
knob; on stovetop kettles the knob sits under the handle's bar, which leaves no room for the
hand. The body is 12.5-19 cm across, wider than a Panda hand opens, and curved without
opposing faces closer than 7 cm: it has no antipodal grasp.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural._vessel import (domed_lid, loop_path_xz, profile_radius, spout_path, swept_bar_xz,
                                                      tube_path)
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform

UNGRASPABLE_PARTS = ("body",)


def _body_profile(r_base, r_top, height, shoulder_start, chamfer):
    prof = [(0.0, 0.0), (r_base - chamfer, 0.0), (r_base, chamfer)]
    for t in np.linspace(0.0, 1.0, 12)[1:]:
        z = chamfer + t * (height - chamfer)
        u = max(0.0, (t - shoulder_start) / (1.0 - shoulder_start))
        prof.append((r_top + (r_base - r_top) * np.cos(0.5 * np.pi * u ** 1.3), z))
    prof.append((0.0, height))
    return prof


def build(rng: np.random.Generator) -> Built:
    electric = rng.random() < 0.5
    chamfer = uniform(rng, 0.004, 0.01)
    knob_style = "mushroom" if rng.random() < 0.5 else "round"
    knob_r = uniform(rng, 0.011, 0.016)             # knob 2.2-3.2 cm across: pads close on it
    knob_h = uniform(rng, 0.02, 0.026)
    if electric:
        r_base = uniform(rng, 0.0625, 0.075)
        r_top = r_base * uniform(rng, 0.75, 0.92)   # a jug narrowing towards the top
        height = uniform(rng, 0.16, 0.20)
        shoulder = uniform(rng, 0.0, 0.2)
        r_lid = r_top * uniform(rng, 0.6, 0.75)     # a lid set into the flat top
        dome, rim_h = uniform(rng, 0.003, 0.008), uniform(rng, 0.003, 0.005)
    else:
        r_base = uniform(rng, 0.075, 0.095)
        r_top = r_base * uniform(rng, 0.45, 0.6)
        height = uniform(rng, 0.11, 0.15)
        shoulder = uniform(rng, 0.15, 0.4)
        r_lid = r_top + uniform(rng, 0.002, 0.004)  # the lid sits on the opening, overhanging it
        dome, rim_h = uniform(rng, 0.008, 0.016), uniform(rng, 0.004, 0.007)
    outer = _body_profile(r_base, r_top, height, shoulder, chamfer)
    body = solids.revolve(outer)
    wall = profile_radius(outer[1:-1])
    lid, z_knob_top = domed_lid(r_lid, height - 0.003, dome, rim_h, knob_r, knob_h, knob_style)

    # Spout on -x: a tapered tube whose root is buried in the body.
    if electric:
        z0 = height - uniform(rng, 0.022, 0.03)
        length = uniform(rng, 0.045, 0.06)
        angle = np.radians(uniform(rng, 25.0, 40.0))
        r0, r1 = uniform(rng, 0.015, 0.019), uniform(rng, 0.009, 0.012)
        bend = 0.0
    else:
        z0 = height * uniform(rng, 0.3, 0.45)
        length = uniform(rng, 0.10, 0.13)
        angle = np.radians(uniform(rng, 40.0, 55.0))
        r0, r1 = uniform(rng, 0.015, 0.019), uniform(rng, 0.0075, 0.0095)
        bend = uniform(rng, -0.25, 0.25)            # S- or C-curved along its length
    path, radii = spout_path(wall, z0, length, angle, r0, r1, bend)
    spout = tube_path(path, radii)
    tip = path[-1]

    # Handle.
    # A flattened grip: 1.6-2.2 cm across (what the fingers close on), 2.2-3 cm deep in the
    # handle's plane, so finger pads press on flat sides.
    thick = uniform(rng, 0.016, 0.022)
    deep = uniform(rng, 0.022, 0.03)
    r_h = deep / 2
    if electric:
        z_top = height - uniform(rng, 0.002, 0.008) - r_h
        z_bot = height * uniform(rng, 0.15, 0.28)
        reach = uniform(rng, 0.026, 0.034) + r_h    # wall -> bar inner side >= 2.6 cm
        loop = loop_path_xz(wall, z_top, z_bot, reach, squareness=uniform(rng, 2.5, 4.0), bury=0.006)
        handle = swept_bar_xz(loop, thick, deep)
        grip = (wall(0.5 * (z_top + z_bot)) + reach, 0.0, 0.5 * (z_top + z_bot))
        hole = (wall(0.5 * (z_top + z_bot)) + 0.5 * (reach - r_h), 0.0, 0.5 * (z_top + z_bot))
    else:
        # uprights rise from the shoulder ahead of and behind the lid; the bar clears the knob by 3.5-6 cm
        x_a = r_lid + r_h + uniform(rng, 0.004, 0.012)
        z_a = float(np.interp(-x_a, [-p[0] for p in outer[2:-1]], [p[1] for p in outer[2:-1]]))
        z_a = min(z_a, height - 0.004)
        z_bar = z_knob_top + uniform(rng, 0.035, 0.06) + r_h
        s = uniform(rng, 2.5, 4.5)                  # squareness of the arch
        a = np.linspace(np.pi, 0.0, 15)
        c, sn = np.cos(a), np.sin(a)
        xs = x_a * np.sign(c) * np.abs(c) ** (2.0 / s)
        zs = z_a - 0.006 + (z_bar - z_a + 0.006) * np.abs(sn) ** (2.0 / s)
        handle = swept_bar_xz(np.column_stack([xs, np.zeros_like(xs), zs]), thick, deep)
        grip = (0.0, 0.0, z_bar)
        hole = (0.0, 0.0, 0.5 * (z_knob_top + z_bar - r_h))

    return Built(
        parts=[("body", body), ("handle", handle), ("spout", spout), ("lid", lid)],
        dims={"body_diameter": 2 * r_base, "body_height": height, "lid_diameter": 2 * r_lid,
              "knob_diameter": 2 * knob_r, "handle_thickness": thick, "handle_depth": deep, "spout_length": length,
              "spout_tip_diameter": 2 * r1, "electric": float(electric)},
        anchors={"handle_grip": grip, "handle_hole_center": hole, "spout_tip": tuple(tip),
                 "knob_top": (0.0, 0.0, z_knob_top)},
    )


SPEC = CategorySpec(
    name="kettle", display_name="kettle", parts=("body", "handle", "spout", "lid"),
    density=250.0, friction=0.7, build=build,      # aluminium, steel or plastic shell, empty: mass of the closed solid
    description="stovetop or electric kettle with a lid and a spout",
)
