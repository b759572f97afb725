"""Wine glass: an open bowl on a stem on a round foot (the base).

The bowl is a tulip or a round balloon (widest at 35-60 % of its height, the rim drawn in);
the stem flares into the foot and into the bowl's bottom (the flares are the stem's). Glass
walls are 2-2.5 mm and the stem 9.6-12 mm across (real ones: 1-1.5 mm and 6-10 mm), so the
collision hulls and a Panda's 7 mm squeeze have something to hold.

Sizes from typical 250-500 ml wine glasses: 16-22 cm tall, bowls 7-9 cm across and 8-11.5
cm tall, stems 6-9.5 cm long, feet 6.5-8.5 cm across; glass, 0.19-0.32 kg.

Graspable: the stem across, the bowl's wall (and rim) pinched between a finger inside and one
outside. The foot (base) is not: it lies flat on the table, so no finger gets under it, and
its edge is 3.5-5 mm tall (a ray across the 6.5-8.5 cm foot leaves through its top or bottom).
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural._vessel import open_shell_profile
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform

UNGRASPABLE_PARTS = ("base",)


def build(rng: np.random.Generator) -> Built:
    r_foot = uniform(rng, 0.0325, 0.0425)
    t_edge = uniform(rng, 0.0035, 0.005)
    t_centre = t_edge + uniform(rng, 0.004, 0.008)  # the foot rises in a low cone to the stem
    r_stem = uniform(rng, 0.0048, 0.006)
    stem_len = uniform(rng, 0.06, 0.095)
    r_max = uniform(rng, 0.035, 0.045)
    bowl_h = uniform(rng, 0.08, 0.115)
    widest = uniform(rng, 0.35, 0.6)               # where the bowl is widest, as a fraction of its height
    r_rim = r_max * uniform(rng, 0.72, 0.92)
    wall = uniform(rng, 0.002, 0.0025)
    bottom = uniform(rng, 0.008, 0.014)             # solid glass at the bowl's bottom
    round_bottom = rng.random() < 0.5               # a balloon, else a tulip (a pointed bottom)

    foot = solids.revolve([(0.0, 0.0), (r_foot - 0.0015, 0.0), (r_foot, 0.0015), (r_foot, t_edge),
                           (0.8 * r_foot, t_edge + 0.25 * (t_centre - t_edge)),
                           (2.2 * r_stem, t_centre), (0.0, t_centre)])

    z_stem0, z_stem1 = t_centre - 0.002, t_centre + stem_len
    flare = 0.008
    stem_prof = [(0.0, z_stem0), (2.0 * r_stem, z_stem0), (1.25 * r_stem, z_stem0 + 0.6 * flare),
                 (r_stem, z_stem0 + 1.5 * flare)]
    stem_prof += [(r_stem, z_stem1 - 1.5 * flare), (1.3 * r_stem, z_stem1 - 0.5 * flare), (2.0 * r_stem, z_stem1 - 0.0005),
                  (2.0 * r_stem, z_stem1 + 0.002), (0.0, z_stem1 + 0.002)]
    stem = solids.revolve(stem_prof, 24)

    # Bowl: outer profile from its bottom point on the axis up to the rim, z from 0.
    r0 = 2.2 * r_stem                                # a small flat bottom where the stem meets it
    outer = [(0.0, 0.0), (r0, 0.0)]
    for u in np.linspace(0.0, 1.0, 12)[1:]:
        if u <= widest:
            r = r0 + (r_max - r0) * np.sin(0.5 * np.pi * u / widest) ** (0.6 if round_bottom else 0.9)
        else:
            v = (u - widest) / (1.0 - widest)
            r = r_rim + (r_max - r_rim) * np.cos(0.5 * np.pi * v) ** 1.5
        outer.append((r, u * bowl_h))
    bowl = solids.revolve(open_shell_profile(outer, wall, bottom)).translate((0.0, 0.0, z_stem1))
    height = z_stem1 + bowl_h
    return Built(
        parts=[("bowl", bowl), ("stem", stem), ("base", foot)],
        dims={"height": height, "bowl_diameter": 2 * r_max, "rim_diameter": 2 * r_rim, "bowl_height": bowl_h,
              "stem_diameter": 2 * r_stem, "stem_length": stem_len, "foot_diameter": 2 * r_foot, "wall": wall},
        anchors={"rim_center": (0.0, 0.0, height), "stem_middle": (0.0, 0.0, 0.5 * (t_centre + z_stem1))},
    )


SPEC = CategorySpec(
    name="wineglass", display_name="wine glass", parts=("bowl", "stem", "base"),
    density=2500.0, friction=0.7, build=build,     # soda-lime glass
    description="stemmed wine glass",
)
