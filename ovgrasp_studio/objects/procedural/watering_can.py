"""Watering can: a round or oval tank (body, with a filler collar on top), a handle over the
top or a loop at the back (+x), and a long tapered spout (-x) from the lower front, rising to
above the tank's top, ending in a small rose (part of the spout).

The tank is solid (it is closed but for the filler); the density is set so the mass is an
empty plastic can's, 0.2-0.6 kg. Sizes from typical 1.5-5 L plastic cans: tanks 11-17 cm
across, 13-21 cm tall, spouts 20-32 cm long and 1.3-2.6 cm thick, handles 1.8-2.4 cm thick.

Graspable: the handle, the spout (a tube under 3 cm; the rose under 5 cm). The tank is 11-17
cm across (an oval one 7-14 cm front to back only where it is widest): not in general.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural._vessel import loop_path_xz, profile_radius, spout_path, tube_path
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform

UNGRASPABLE_PARTS = ("body",)


def build(rng: np.random.Generator) -> Built:
    r = uniform(rng, 0.055, 0.085)
    height = uniform(rng, 0.13, 0.21)
    oval = rng.random() < 0.4
    depth_scale = uniform(rng, 0.65, 0.85) if oval else 1.0   # y extent / x extent
    dome = uniform(rng, 0.008, 0.025)
    chamfer = uniform(rng, 0.005, 0.012)
    taper = uniform(rng, 0.9, 1.0)                  # a little narrower at the top
    prof = [(0.0, 0.0), (r - chamfer, 0.0), (r, chamfer)]
    r_top = r * taper
    z_sh = height - dome
    for t in np.linspace(0.0, 1.0, 5)[1:]:
        prof.append((r + (r_top - r) * t + 1e-4 * t * t, chamfer + t * (z_sh - 0.006 - chamfer)))
    for a in np.linspace(0.0, 0.5 * np.pi, 7)[1:-1]:  # the domed top, as a quarter ellipse
        prof.append((r_top * np.cos(a), z_sh - 0.006 + (dome + 0.006) * np.sin(a)))
    prof.append((0.0, height))
    tank = solids.revolve(prof)
    wall = profile_radius(prof[1:-3])

    def top_z(x: float) -> float:                   # height of the dome above |x| on y = 0
        u = min(abs(x) / r_top, 1.0)
        return z_sh - 0.006 + (dome + 0.006) * np.sqrt(max(0.0, 1.0 - u * u))

    r_fill = uniform(rng, 0.022, 0.032)
    x_fill = uniform(rng, -0.1, 0.3) * r_top
    collar = solids.cylinder_between((x_fill, 0, top_z(x_fill + np.sign(x_fill) * r_fill) - 0.006),
                                     (x_fill, 0, height + uniform(rng, 0.006, 0.014)), r_fill, segments=32)
    body = tank + collar
    if oval:
        body = body.scale((1.0, depth_scale, 1.0))

    # Spout from the lower front, its rose a little above the tank's top.
    z0 = height * uniform(rng, 0.1, 0.25)
    length = uniform(rng, 0.2, 0.32)
    z_tip = height + uniform(rng, 0.0, 0.04)
    angle = float(np.arcsin(np.clip((z_tip - z0) / length, 0.3, 0.85)))
    r0, r1 = uniform(rng, 0.01, 0.013), uniform(rng, 0.0065, 0.008)
    path, radii = spout_path(wall, z0, length, angle, r0, r1, bend=uniform(rng, -0.04, 0.04), n=8)
    tip, back = path[-1], path[-1] - path[-2]
    back /= np.linalg.norm(back)
    rose_r = uniform(rng, 0.015, 0.024)
    rose = solids.cylinder_between(tip - 0.004 * back, tip + uniform(rng, 0.01, 0.016) * back, r1 + 0.002,
                                   segments=24, radius_end=rose_r)
    spout = tube_path(path, radii) + rose

    thick = uniform(rng, 0.018, 0.024)
    r_h = thick / 2
    over_top = rng.random() < 0.55
    anchors = {}
    if over_top:
        x_front, x_back = -uniform(rng, 0.35, 0.6) * r_top, uniform(rng, 0.55, 0.8) * r_top
        z_bar = height + uniform(rng, 0.045, 0.07) + r_h
        a = np.linspace(np.pi, 0.0, 13)
        s = uniform(rng, 2.5, 4.0)
        c, sn = np.cos(a), np.sin(a)
        xm, xr = 0.5 * (x_front + x_back), 0.5 * (x_back - x_front)
        xs = xm + xr * np.sign(c) * np.abs(c) ** (2.0 / s)
        z_ends = np.array([top_z(x) for x in xs]) - 0.006
        zs = z_ends + (z_bar - z_ends) * np.abs(sn) ** (2.0 / s)
        handle = tube_path(np.column_stack([xs, np.zeros_like(xs), zs]), r_h)
        grip = (xm, 0.0, z_bar)
    else:
        z_top = z_sh - 0.008 - r_h
        z_bot = height * uniform(rng, 0.2, 0.4)
        hole = uniform(rng, 0.032, 0.042)
        loop = loop_path_xz(wall, z_top, z_bot, hole + r_h, squareness=uniform(rng, 2.5, 4.0), bury=0.006)
        handle = tube_path(loop, r_h)
        z_mid = 0.5 * (z_top + z_bot)
        grip = (wall(z_mid) + hole + r_h, 0.0, z_mid)
        anchors["handle_hole_center"] = (wall(z_mid) + 0.5 * hole, 0.0, z_mid)
    return Built(
        parts=[("body", body), ("handle", handle), ("spout", spout)],
        dims={"tank_diameter": 2 * r, "tank_depth": 2 * r * depth_scale, "tank_height": height,
              "spout_length": length, "spout_root_diameter": 2 * r0, "rose_diameter": 2 * rose_r,
              "handle_thickness": thick, "over_top_handle": float(over_top)},
        anchors={"handle_grip": grip, "spout_tip": tuple(tip), **anchors},
    )


SPEC = CategorySpec(
    name="watering_can", display_name="watering can", parts=("body", "handle", "spout"),
    density=150.0, friction=0.8, build=build,      # plastic shell, empty: mass of the closed solid
    description="plastic watering can with a long spout",
)
