"""Trigger spray bottle: a round or oval bottle (body) with a shoulder, a screw collar (the
neck), a sprayer head over it whose front ends in the nozzle, and a trigger hanging below the
head's front, in front of the collar. The head and its nozzle tip are one part, "nozzle";
nozzle and trigger point +x.

Sizes from typical 500-750 ml trigger sprayers: bottles 6-7 cm round or 7-9 x 4.5-6 cm oval,
14-20 cm to the shoulder, 23-31 cm tall with the head; collars 2.8-3.6 cm across (28 mm
closures); triggers 4-5.2 cm long and 1.7-2.2 cm wide. Partly full: the density is the
bottle category's (0.25-0.6 kg).

Graspable everywhere: the body across (under 7.2 cm), the collar, the head across its
2.2-3 cm width, the trigger across its 1.7-2.2 cm width.
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural._vessel import sphere, union
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def _ellipsoid(center, a: float, b: float, c: float) -> m3.Manifold:
    return sphere((0, 0, 0), 1.0, 16).scale((a, b, c)).translate(tuple(float(v) for v in center))


def build(rng: np.random.Generator) -> Built:
    oval = rng.random() < 0.5
    if oval:
        width = uniform(rng, 0.07, 0.09)           # across (y): the wide, labelled faces look along the nozzle
        depth = uniform(rng, 0.045, 0.06)          # along the nozzle (x)
    else:
        width = depth = uniform(rng, 0.06, 0.07)
    h_body = uniform(rng, 0.14, 0.20)
    h_sh = uniform(rng, 0.02, 0.035)
    r_collar = uniform(rng, 0.014, 0.018)
    h_collar = uniform(rng, 0.018, 0.025)
    r_seat = 0.9 * r_collar                         # the shoulder ends inside the collar
    edge = uniform(rng, 0.003, 0.008)

    # Body: a round profile scaled to the oval footprint; the collar sleeves over its top.
    r = 0.5 * width
    prof = [(0.0, 0.0), (r - edge, 0.0), (r - 0.3 * edge, 0.3 * edge), (r, edge)]
    waist = uniform(rng, 0.0, 0.004) if rng.random() < 0.5 else 0.0   # a grip waist
    for t in np.linspace(0.0, 1.0, 6)[1:]:
        prof.append((r - waist * np.sin(np.pi * t), edge + t * (h_body - edge)))
    for t in np.linspace(0.0, 1.0, 7)[1:]:
        prof.append((r_seat + (r - r_seat) * 0.5 * (1 + np.cos(np.pi * t)), h_body + t * h_sh))
    prof.append((0.0, h_body + h_sh))
    body = solids.revolve(prof).scale((depth / width, 1.0, 1.0))
    z_sh = h_body + h_sh
    neck = solids.cylinder_between((0, 0, z_sh - 0.004), (0, 0, z_sh + h_collar), r_collar, segments=32)

    # Head: a tapered rounded block from over the collar to ahead of it, with the nozzle tip.
    head_h = uniform(rng, 0.03, 0.042)
    head_w = uniform(rng, 0.022, 0.03)
    head_len = uniform(rng, 0.055, 0.075)
    x_back = -r_collar - uniform(rng, 0.0, 0.006)
    x_front = x_back + head_len
    shroud_h = uniform(rng, 0.01, 0.02)             # the sprayer's stem between the collar and the head
    shroud = solids.cylinder_between((0, 0, z_sh + h_collar - 0.003), (0, 0, z_sh + h_collar + shroud_h + 0.003),
                                     r_collar * uniform(rng, 0.8, 0.92), segments=24)
    z0 = z_sh + h_collar + shroud_h
    front_h = head_h * uniform(rng, 0.55, 0.75)
    back = solids.box((0.012, head_w, head_h), (x_back + 0.006, 0.0, z0 + head_h / 2))
    front = solids.box((0.01, head_w * 0.85, front_h), (x_front - 0.005, 0.0, z0 + head_h - front_h / 2))
    head = m3.Manifold.batch_hull([back, front,
                                   _ellipsoid((x_back + 0.012, 0, z0 + head_h), 0.012, head_w / 2, 0.006)])
    r_tip = uniform(rng, 0.005, 0.0075)
    z_tip = z0 + head_h - front_h / 2
    tip = solids.cylinder_between((x_front - 0.003, 0, z_tip), (x_front + uniform(rng, 0.007, 0.012), 0, z_tip),
                                  r_tip, segments=16)
    nozzle = head + tip + shroud

    # Trigger: a curved lever from under the head's front, hanging down and a little forward.
    t_w = uniform(rng, 0.017, 0.022)                # across (y)
    t_t = uniform(rng, 0.01, 0.013)                 # front to back
    x_p = x_front - uniform(rng, 0.012, 0.02)
    x_p = max(x_p, r_collar + 0.006 + t_t / 2)
    z_p = z0 + (head_h - front_h) * (x_p - x_back) / (x_front - x_back) + 0.004   # inside the head's underside
    sweep = uniform(rng, 0.006, 0.016)              # the lower end sticks forward

    def shoulder_z(x: float) -> float:              # the body's top surface height at x (y = 0)
        rho = x * width / depth
        if rho >= r:
            return h_body
        return h_body + h_sh * float(np.arccos(np.clip(2.0 * (rho - r_seat) / (r - r_seat) - 1.0, -1.0, 1.0))) / np.pi

    # 6 mm clear of the shoulder under its back edge, at the top and at the bottom
    clear = max(shoulder_z(x_p - 0.5 * t_t), shoulder_z(x_p + sweep - 0.5 * t_t)) + 0.006 + 0.5 * t_t
    length = min(uniform(rng, 0.04, 0.052), z_p - clear)
    pts = [(x_p + sweep * (u ** 2), z_p - length * u) for u in np.linspace(0.0, 1.0, 6)]
    trigger = union([m3.Manifold.batch_hull([_ellipsoid((x0, 0, zz0), t_t / 2, t_w / 2, t_t / 2),
                                             _ellipsoid((x1, 0, zz1), t_t / 2, t_w / 2, t_t / 2)])
                     for (x0, zz0), (x1, zz1) in zip(pts[:-1], pts[1:])])
    height = z0 + head_h
    return Built(
        parts=[("body", body), ("neck", neck), ("trigger", trigger), ("nozzle", nozzle)],
        dims={"body_width": width, "body_depth": depth, "body_height": h_body, "collar_diameter": 2 * r_collar,
              "head_width": head_w, "head_height": head_h, "trigger_length": length, "trigger_width": t_w,
              "height": height},
        anchors={"nozzle_tip": (x_front + 0.01, 0.0, z_tip), "trigger_middle": (x_p + 0.3 * sweep, 0.0, z_p - 0.5 * length)},
    )


SPEC = CategorySpec(
    name="spray_bottle", display_name="spray bottle", parts=("body", "neck", "trigger", "nozzle"),
    density=600.0, friction=0.8, build=build,      # plastic bottle, partly full
    description="trigger spray bottle",
)
