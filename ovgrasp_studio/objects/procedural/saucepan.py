"""Saucepan: a deep open pot (body, with its top band as the rim) and one long handle on +x,
either a flat tapered bar or a round tube that rises and levels out.

Sizes from typical 1-3 L saucepans: 14-20 cm across, 7-12 cm deep, walls 2.5-4 mm, handles
15-21 cm long and 1.8-3 cm wide; aluminium (or aluminium-clad steel), 0.6-1.2 kg.

Graspable everywhere: the handle; the wall (body) and the rim pinched between a finger inside
and one outside.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural._vessel import tube_path
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    r_base = uniform(rng, 0.07, 0.095)
    r_top = r_base + uniform(rng, 0.0, 0.01)
    height = uniform(rng, 0.07, 0.12)
    wall = uniform(rng, 0.0025, 0.004)
    floor = uniform(rng, 0.004, 0.006)
    corner = uniform(rng, 0.006, 0.014)
    rim_h = uniform(rng, 0.009, 0.013)
    outer = [(0.0, 0.0), (r_base - corner, 0.0)]
    for a in np.linspace(0.0, 1.0, 4)[1:]:
        outer.append((r_base - corner + corner * np.sin(a * np.pi / 2), corner * (1 - np.cos(a * np.pi / 2))))
    outer.append((r_top, height))
    thickness = [floor] + [wall] * (len(outer) - 2)
    pan = solids.revolve(solids.shell_profile(outer, thickness))
    rim, body = pan.split_by_plane((0.0, 0.0, 1.0), height - rim_h)

    length = uniform(rng, 0.15, 0.21)
    z0 = height - rim_h - uniform(rng, 0.012, 0.025)
    x0 = r_base + (r_top - r_base) * z0 / height - 0.5 * wall
    tube = rng.random() < 0.4
    if tube:
        r_h = uniform(rng, 0.009, 0.012)             # 1.8-2.4 cm round grip
        rise = uniform(rng, 0.02, 0.045)
        t = np.linspace(0.0, 1.0, 8)
        path = np.column_stack([x0 + length * t, np.zeros_like(t), z0 + rise * np.sin(0.5 * np.pi * np.minimum(1.0, 1.6 * t))])
        handle = tube_path(path, r_h)
        width = thick = 2 * r_h
    else:
        width = uniform(rng, 0.022, 0.03)
        thick = uniform(rng, 0.012, 0.018)
        tilt = np.radians(uniform(rng, 8.0, 20.0))
        end = (x0 + length * np.cos(tilt), 0.0, z0 + length * np.sin(tilt))
        handle = solids.prism_between(solids.rounded_rect(width, thick, 0.4 * thick), (x0, 0, z0), end,
                                      up=(-np.sin(tilt), 0, np.cos(tilt)), scale_end=uniform(rng, 0.8, 1.0))
    handle = handle - solids.shell_cavity(outer, thickness)
    return Built(
        parts=[("body", body), ("handle", handle), ("rim", rim)],
        dims={"diameter": 2 * r_top, "height": height, "wall": wall, "handle_length": length,
              "handle_width": width, "handle_thickness": thick, "tube_handle": float(tube)},
        anchors={"rim_center": (0.0, 0.0, height), "handle_grip": (x0 + 0.6 * length, 0.0, z0)},
    )


SPEC = CategorySpec(
    name="saucepan", display_name="saucepan", parts=("body", "handle", "rim"),
    density=2700.0, friction=0.7, build=build,     # aluminium
    description="saucepan with one long handle",
)
