"""Pitcher (jug): an open thick-walled body, a tall side loop handle (+x) and a pouring lip
(the spout) on -x: the top band of the wall pulled out into a beak.

Sizes from typical 1-2 L jugs: 9-12 cm across, 17-24 cm tall, glass or ceramic walls
3-4.5 mm, handles 1.4-2 cm thick with a hole a 2 cm finger passes through; 0.5-1 kg empty.

Graspable everywhere: the handle; the wall (body) and the lip (spout) pinched between a
finger inside the mouth and one outside.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural._vessel import loop_path_xz, profile_radius, tube_path, wedge
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform

SLEEVE = 0.0003   # m: the spout piece's walls stand this far proud of the body's


def build(rng: np.random.Generator) -> Built:
    r_base = uniform(rng, 0.045, 0.055)
    r_mid = r_base * uniform(rng, 0.92, 1.12)       # tapered, straight or bellied
    r_neck = r_base * uniform(rng, 0.85, 1.0)
    flare = uniform(rng, 0.002, 0.006)              # the rim turns out a little
    height = uniform(rng, 0.17, 0.23)
    wall = uniform(rng, 0.003, 0.0045)
    floor = uniform(rng, 0.006, 0.009)
    lip_h = uniform(rng, 0.035, 0.05)               # the band pulled out into the spout
    chamfer = 0.004

    outer = [(0.0, 0.0), (r_base - chamfer, 0.0), (r_base, chamfer)]
    z_neck = height - lip_h
    for t in np.linspace(0.0, 1.0, 7)[1:]:          # foot -> neck: one smooth bulge
        z = chamfer + t * (z_neck - chamfer)
        r = r_base + (r_neck - r_base) * t + (r_mid - 0.5 * (r_base + r_neck)) * np.sin(np.pi * t) + 1e-4 * t * t
        outer.append((r, z))
    for t in np.linspace(0.0, 1.0, 5)[1:]:          # neck -> rim: the flare, curved so no two segments are collinear
        outer.append((r_neck + flare * t ** 2, z_neck + t * lip_h))
    thickness = [floor] + [wall] * (len(outer) - 2)
    shell = solids.revolve(solids.shell_profile(outer, thickness))

    # The spout: pull the lip band on -x outwards (and a little up), most at the rim.
    half_angle = uniform(rng, 38.0, 50.0)
    reach = uniform(rng, 0.02, 0.032)
    rise = uniform(rng, 0.003, 0.008)

    def pull(v: np.ndarray) -> np.ndarray:
        phi = np.degrees(np.arctan2(v[:, 1], v[:, 0]))
        off = np.abs(180.0 - np.abs(phi))                              # degrees from -x
        w = np.where(off < half_angle, np.cos(0.5 * np.pi * off / half_angle) ** 2, 0.0)
        u = np.clip((v[:, 2] - z_neck) / lip_h, 0.0, 1.0) ** 2
        out = v.copy()
        out[:, 0] -= reach * w * u
        out[:, 2] += rise * w * u
        return out

    # cut first, then warp the cut piece: its cut faces lie where the pull is zero, so they
    # still meet the body's exactly
    # The body loses the lip band's sector on -x; the spout is that sector of a shell 0.3 mm
    # thicker on each side (and 3 degrees / 3 mm larger), pulled out: it overlaps the body's cut
    # edges with real volume, so the union has no coincident faces.
    body = shell - wedge(half_angle, 180.0, 0.3, z_neck, height + 0.05)
    grown = [(r + SLEEVE, z) for r, z in outer[1:]]
    grown = [(0.0, -SLEEVE)] + grown[:-1] + [(grown[-1][0], height + SLEEVE)]
    thick = solids.revolve(solids.shell_profile(grown, [floor + 2 * SLEEVE] + [wall + 2 * SLEEVE] * (len(grown) - 2)))
    spout = (thick ^ wedge(half_angle + 3.0, 180.0, 0.3, z_neck - 0.003, height + 0.05)).warp_batch(pull)

    # Handle on +x: from just under the rim band to the lower half.
    r_h = uniform(rng, 0.007, 0.01)
    z_top = height - uniform(rng, 0.012, 0.025) - r_h
    z_bot = height * uniform(rng, 0.3, 0.42)
    radius = profile_radius(outer[1:])
    hole_w = uniform(rng, 0.026, 0.036)
    loop = loop_path_xz(radius, z_top, z_bot, hole_w + r_h, squareness=uniform(rng, 2.2, 4.0), bury=0.5 * wall)
    handle = tube_path(loop, r_h) - solids.shell_cavity(outer, thickness)
    z_mid = 0.5 * (z_top + z_bot)

    return Built(
        parts=[("body", body), ("handle", handle), ("spout", spout)],
        dims={"body_diameter": 2 * max(r_base, r_mid, r_neck + flare), "height": height + rise, "wall": wall,
              "handle_thickness": 2 * r_h, "handle_hole_width": hole_w, "handle_hole_height": z_top - z_bot - 2 * r_h,
              "spout_reach": reach},
        anchors={"handle_grip": (radius(z_mid) + hole_w + r_h, 0.0, z_mid),
                 "handle_hole_center": (radius(z_mid) + 0.5 * hole_w, 0.0, z_mid),
                 "spout_tip": (-(r_neck + flare + reach), 0.0, height + rise), "rim_center": (0.0, 0.0, height)},
    )


SPEC = CategorySpec(
    name="pitcher", display_name="pitcher", parts=("body", "handle", "spout"),
    density=2300.0, friction=0.7, build=build,     # glass or glazed ceramic
    description="glass or ceramic jug with a handle and a pouring lip",
)
