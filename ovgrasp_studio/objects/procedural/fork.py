"""Fork lying face-up: a flat steel blank (3 or 4 tines, a palm, a neck, a handle) bent like a real one.

The blank is bent along x: the tines curl up towards their tips, the back of the head rests on
the table, the handle arches up over the neck and comes down again so its end rests on the
table too. "tines" is the head: the tines and the palm they grow from, up to the neck.
Tines are >= 2.2 mm thick and wide, so they simulate.
Sizes: 15-21 cm long, heads 2.1-2.9 cm wide with 3.2-4.6 cm tines, handles 1.7-2.6 cm wide
at the end (salad to dinner forks, EN/ISO cutlery catalogue dimensions).
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np
from scipy.interpolate import PchipInterpolator

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.bending import Centreline, bend_xz
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    n_tines = 4 if rng.random() < 0.7 else 3
    tine_len = uniform(rng, 0.032, 0.046)
    w_tine = uniform(rng, 0.0026, 0.0034)
    gap = uniform(rng, 0.0022, 0.003)
    head_w = n_tines * w_tine + (n_tines - 1) * gap + (0.004 if n_tines == 3 else 0.0)   # 3-tine forks: wider tines
    if n_tines == 3:
        w_tine += 0.004 / 3
    palm = uniform(rng, 0.008, 0.012)
    taper = uniform(rng, 0.012, 0.02)
    neck_len = uniform(rng, 0.02, 0.035)
    w_neck = uniform(rng, 0.005, 0.008)
    w_end = uniform(rng, 0.017, 0.026)
    total = uniform(rng, 0.15, 0.21)
    th = uniform(rng, 0.0022, 0.0028)

    # The blank, along +u from the tine tips (u = 0) to the handle's end (u = total).
    tines = m3.CrossSection()
    for k in range(n_tines):
        y = -head_w / 2 + w_tine / 2 + k * (w_tine + gap)
        tip = 0.35 * w_tine
        tines += solids.polygon([(0.0, y - tip), (0.005, y - w_tine / 2), (tine_len + 0.001, y - w_tine / 2),
                                 (tine_len + 0.001, y + w_tine / 2), (0.005, y + w_tine / 2), (0.0, y + tip)])
    u_palm = tine_len + palm
    u_neck = u_palm + taper
    r_end = w_end / 2
    head = solids.polygon([(tine_len, -head_w / 2), (u_palm, -head_w / 2), (u_neck, -w_neck / 2),
                           (u_neck, w_neck / 2), (u_palm, head_w / 2), (tine_len, head_w / 2)])
    u_grip = u_neck + neck_len
    neck = solids.polygon([(u_neck - 0.001, -w_neck / 2), (u_grip, -w_neck / 2), (u_grip, w_neck / 2),
                           (u_neck - 0.001, w_neck / 2)])
    grip = m3.CrossSection.hull(solids.polygon([(u_grip - 0.001, -w_neck / 2), (u_grip, -w_neck / 2),
                                                (u_grip, w_neck / 2), (u_grip - 0.001, w_neck / 2)])
                                + m3.CrossSection.circle(r_end, 24).translate((total - r_end, 0.0)))
    # round the roots of the gaps between the tines (a 1 mm fillet)
    outline = (tines + head + neck + grip).offset(0.001, m3.JoinType.Round, circular_segments=16).offset(
        -0.001, m3.JoinType.Round, circular_segments=16).simplify(1e-5)
    blank = solids.slab(outline, -th / 2, th)

    # Centreline heights (of the blank's mid-plane) at key points along u: tips up, head down,
    # an arch over the neck and the grip, the end down again.
    lift = uniform(rng, 0.007, 0.012)               # tine tips curl up (and leave room to pinch them)
    arch = uniform(rng, 0.006, 0.012)
    u_low = tine_len + 0.5 * palm
    u_arch = u_grip + 0.25 * (total - u_grip)
    z_of = PchipInterpolator([0.0, u_low, u_arch, total], [th / 2 + lift, th / 2, th / 2 + arch, th / 2 + 0.0002])
    xs = np.linspace(0.0, total + 0.005, 120)      # slopes stay < 10 deg, so arclength ~ x
    line = Centreline(np.column_stack([xs, z_of(np.clip(xs, 0.0, total))]))
    fork = bend_xz(blank, line)
    x_cut = float(line.at(np.array([u_neck + 0.003]))[0][0, 0])
    handle, head_part = fork.split_by_plane((1.0, 0.0, 0.0), x_cut)
    return Built(
        parts=[("handle", handle), ("tines", head_part)],
        dims={"length": total, "tines": n_tines, "tine_length": tine_len, "head_width": head_w,
              "tine_width": w_tine, "thickness": th, "handle_width": w_end, "neck_width": w_neck},
    )


SPEC = CategorySpec(
    name="fork", display_name="fork", parts=("handle", "tines"),
    density=7900.0, friction=0.6, build=build,     # stainless steel
    description="steel table fork lying face-up",
)
