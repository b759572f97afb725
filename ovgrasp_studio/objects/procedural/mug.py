"""Mug: a thick-walled cup (body, with its top band as the rim) and a D-shaped handle.

The handle hole is sized for a Panda fingertip (pads ~1.8 cm wide): at least 2.4 cm clear
from the wall to the grip bar and 3.4 cm tall, so a 2 cm square finger passes through.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    r_top = uniform(rng, 0.035, 0.0475)            # body diameter 7-9.5 cm
    r_bot = r_top * uniform(rng, 0.94, 1.0)        # mugs flare slightly towards the top
    height = uniform(rng, 0.088, 0.11)
    wall = uniform(rng, 0.004, 0.006)
    floor = uniform(rng, 0.006, 0.01)
    rim_h = uniform(rng, 0.008, 0.012)

    outer = [(0.0, 0.0), (r_bot, 0.0), (r_top, height)]
    cup = solids.revolve(solids.shell_profile(outer, [floor, wall]))
    rim, body = cup.split_by_plane((0.0, 0.0, 1.0), height - rim_h)

    # Handle: centreline of a tube of radius r around a rounded-rectangle hole.
    r = uniform(rng, 0.0045, 0.006)                # grip bar ~0.9-1.2 cm thick
    hole_w = uniform(rng, 0.024, 0.030)            # wall -> inner side of the grip bar
    hole_h_max = min(0.05, height - rim_h - 0.008 - 4 * r)
    hole_h = uniform(rng, 0.034, hole_h_max)
    corner = uniform(rng, 0.004, 0.012)            # inner corner radius of the hole
    bend = corner + r
    z_lo = 0.006 + hole_h / 2 + 2 * r
    z_hi = height - rim_h - 0.002 - hole_h / 2 - 2 * r
    z_mid = uniform(rng, z_lo, max(z_lo, min(z_hi, 0.6 * height)))

    def wall_radius(z: float) -> float:
        return r_bot + (r_top - r_bot) * z / height

    x_bar = wall_radius(z_mid) + hole_w + r
    z_top, z_bot = z_mid + hole_h / 2 + r, z_mid - hole_h / 2 - r
    overlap = 0.5 * r                               # straight pieces reach into the bends
    pieces = [
        solids.tube_arc_xz((x_bar - bend, z_top - bend), bend, r, 0.0, 90.0),
        solids.tube_arc_xz((x_bar - bend, z_bot + bend), bend, r, -90.0, 90.0),
        solids.cylinder_between((x_bar, 0, z_bot + bend - overlap), (x_bar, 0, z_top - bend + overlap), r),
    ]
    for z in (z_top, z_bot):
        start = wall_radius(z) - wall / 2           # root buried in the wall
        pieces.append(solids.cylinder_between((start, 0, z), (x_bar - bend + overlap, 0, z), r))
    handle = pieces[0]
    for piece in pieces[1:]:
        handle = handle + piece
    handle = handle - solids.shell_cavity(outer, [floor, wall])

    return Built(
        parts=[("body", body), ("rim", rim), ("handle", handle)],
        dims={
            "body_diameter": 2 * r_top, "height": height, "wall": wall, "rim_height": rim_h,
            "handle_thickness": 2 * r, "handle_hole_width": hole_w, "handle_hole_height": hole_h,
            "handle_hole_corner_radius": corner,
        },
        anchors={
            "handle_hole_center": (wall_radius(z_mid) + hole_w / 2, 0.0, z_mid),
            "handle_grip_bar": (x_bar, 0.0, z_mid),
            "rim_center": (0.0, 0.0, height),
        },
    )


SPEC = CategorySpec(
    name="mug", display_name="mug", parts=("handle", "body", "rim"),
    density=2300.0, friction=0.9, build=build,     # ceramic; glazed, but fingers grip it
    description="ceramic mug with a D-shaped handle",
)
