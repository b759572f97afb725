"""Cooking pot: a wide body with a rolled rim, a domed lid with a knob, and two side handles
(on +x and -x; "handles" is one part, as a pair of scissors' are).

Handles are horizontal loops (a 1.2-1.8 cm tube around a hole a 2 cm finger passes through)
or solid ear tabs (1.5-2.2 cm thick). The body is solid (the lid closes it); the density is
set so the mass is an empty aluminium or thin-steel pot's, 0.6-1.5 kg. Sizes from typical 2.5-6 L stockpots
and casseroles: 18-26 cm across, 9-14 cm tall to the rim.

Graspable: the handles and the lid (by its knob). The body is 18-26 cm across, far wider than
a Panda hand opens: it has no antipodal grasp.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural._vessel import domed_lid, loop_path_xz, tube_path, union
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform

UNGRASPABLE_PARTS = ("body",)


def build(rng: np.random.Generator) -> Built:
    r_bot = uniform(rng, 0.085, 0.12)
    r_top = r_bot * uniform(rng, 1.0, 1.06)         # straight or slightly flared walls
    height = uniform(rng, 0.09, 0.14)
    chamfer = uniform(rng, 0.006, 0.015)
    bead = uniform(rng, 0.002, 0.004)               # rolled rim
    outer = [(0.0, 0.0), (r_bot - chamfer, 0.0)]
    for a in np.linspace(0.0, 0.5 * np.pi, 4)[1:]:
        outer.append((r_bot - chamfer + chamfer * np.sin(a), chamfer * (1 - np.cos(a))))
    outer += [(r_top, height - 0.008), (r_top + bead, height - 0.005), (r_top + bead, height - 0.002),
              (r_top, height), (0.0, height)]
    body = solids.revolve(outer)

    knob_r = uniform(rng, 0.013, 0.019)
    lid, z_knob_top = domed_lid(r_top + bead + uniform(rng, 0.001, 0.003), height - 0.003,
                                uniform(rng, 0.012, 0.025), uniform(rng, 0.003, 0.006), knob_r,
                                uniform(rng, 0.022, 0.03), "mushroom" if rng.random() < 0.6 else "round")

    z_h = height - uniform(rng, 0.02, 0.035)        # handles under the rim: a finger fits between them and the lid
    r_wall = r_bot + (r_top - r_bot) * z_h / height
    loop = rng.random() < 0.65
    pieces = []
    if loop:
        r_h = uniform(rng, 0.006, 0.009)
        span = uniform(rng, 0.07, 0.1)              # along the wall
        hole = uniform(rng, 0.026, 0.034)           # wall -> inner side of the grip
        tilt = np.radians(uniform(rng, 0.0, 20.0))  # loops rise a little outwards

        def wall_at(y: float) -> float:
            return float(np.sqrt(max(r_wall ** 2 - y ** 2, 0.0)))

        pts = loop_path_xz(wall_at, span / 2, -span / 2, hole + r_h, squareness=uniform(rng, 2.5, 4.0), bury=0.005)
        for sign in (1.0, -1.0):
            x, y = sign * pts[:, 0], pts[:, 2]
            z = z_h + np.maximum(np.abs(x) - r_wall, 0.0) * np.tan(tilt)
            pieces.append(tube_path(np.column_stack([x, y, z]), r_h))
        thick, reach = 2 * r_h, hole + 2 * r_h
    else:
        thick = uniform(rng, 0.015, 0.022)
        width = uniform(rng, 0.07, 0.1)
        reach = uniform(rng, 0.035, 0.045)
        tab = solids.prism_between(solids.rounded_rect(width, thick, 0.45 * thick), (r_wall - 0.01, 0, z_h),
                                   (r_wall + reach, 0, z_h), up=(0, 0, 1), scale_end=uniform(rng, 0.7, 0.9))
        pieces = [tab, tab.rotate((0.0, 0.0, 180.0))]
    handles = union(pieces)

    return Built(
        parts=[("body", body), ("handles", handles), ("lid", lid)],
        dims={"body_diameter": 2 * (r_top + bead), "body_height": height, "knob_diameter": 2 * knob_r,
              "handle_thickness": thick, "handle_reach": reach, "loop_handles": float(loop)},
        anchors={"knob_top": (0.0, 0.0, z_knob_top), "handle_grip": (r_wall + reach - 0.5 * thick, 0.0, z_h)},
    )


SPEC = CategorySpec(
    name="pot", display_name="cooking pot", parts=("body", "handles", "lid"),
    density=220.0, friction=0.7, build=build,      # aluminium or thin steel, empty: mass of the closed solid
    description="cooking pot with two side handles and a lid",
)
