"""Ladle resting on its bowl: a deep round shell with a small flat foot and a long flat handle along +x.

The handle leaves the rim rising, then runs down to the table: style "flat" ends lying flat on
the table, style "hook" ends in a hook curled upwards (for hanging on a pot), resting on the
hook's bend. The ladle thus rests on the bowl's foot and the handle's end.
Sizes: bowls 7-10 cm across and 3-5 cm deep, handles 20-28 cm long, 1.2-2.5 cm wide and
2.5-3.5 mm thick; 26-35 cm overall (stainless soup ladles, kitchenware catalogue dimensions).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.bending import Centreline, bend_xz
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform
from ovgrasp_studio.objects.procedural.spoon import flat_handle


def build(rng: np.random.Generator) -> Built:
    r_rim = uniform(rng, 0.035, 0.05)
    depth = r_rim * uniform(rng, 0.7, 1.0)
    r_foot = r_rim * uniform(rng, 0.25, 0.4)
    wall = uniform(rng, 0.002, 0.0028)
    length = uniform(rng, 0.20, 0.28)               # handle, along its centreline
    w_root = uniform(rng, 0.010, 0.013)
    w_end = uniform(rng, 0.018, 0.025)
    th = uniform(rng, 0.0025, 0.0035)
    hump = uniform(rng, 0.005, 0.015)
    hook = rng.random() < 0.5

    outer = [(0.0, 0.0), (r_foot, 0.0)]
    for phi in np.linspace(0.0, np.pi / 2, 9)[1:]:
        outer.append((r_foot + (r_rim - r_foot) * np.sin(phi), depth * (1 - np.cos(phi))))
    thickness = [wall] * (len(outer) - 1)
    bowl = solids.revolve(solids.shell_profile(outer, thickness))

    # Handle centreline in the xz plane: root in the rim, a hump, then down to the table.
    x0 = r_rim - wall / 2
    z0 = depth - th / 2 + 0.0004                    # top 0.4 mm above the rim plane
    rest = th / 2 + 0.0002
    run = 0.8 * length
    flat = 0.03 if not hook else 0.006
    xs_key = [x0, x0 + 0.035, x0 + run, x0 + run + flat]
    zs_key = [z0, z0 + hump, rest, rest]
    z_of = PchipInterpolator(xs_key, zs_key)
    xs = np.linspace(x0, xs_key[-1], 100)
    pts = np.column_stack([xs, z_of(xs)])
    if hook:
        r_hook = uniform(rng, 0.010, 0.015) + th / 2
        sweep = np.radians(uniform(rng, 110.0, 160.0))
        cx, cz = pts[-1, 0], pts[-1, 1] + r_hook
        a = np.linspace(0.0, sweep, 14)[1:]
        pts = np.vstack([pts, np.column_stack([cx + r_hook * np.sin(a), cz - r_hook * np.cos(a)])])
    line = Centreline(pts)
    blank_len = line.length - 0.001
    handle = bend_xz(flat_handle(blank_len, w_root, w_root, w_end, 0.15 * blank_len, th, root_back=0.0), line, refine=0.006)
    handle = handle - solids.shell_cavity(outer, thickness)
    return Built(
        parts=[("handle", handle), ("bowl", bowl)],
        dims={"bowl_diameter": 2 * r_rim, "bowl_depth": depth, "wall": wall, "handle_length": blank_len,
              "handle_width": w_end, "handle_thickness": th, "hook": float(hook)},
        anchors={"bowl_center": (0.0, 0.0, wall)},
    )


SPEC = CategorySpec(
    name="ladle", display_name="ladle", parts=("handle", "bowl"),
    density=7900.0, friction=0.6, build=build,     # stainless steel
    description="stainless steel soup ladle",
)
