"""Flat paintbrush lying on its wide face: a wooden handle along -x, a metal ferrule, a bristle block along +x.

The ferrule is the thickest part, so the brush rests on it and on the end of its handle.
Style: a "beavertail" handle (narrow behind the ferrule, then a wide paddle with a round end)
or a straight sash handle (long, slowly tapering). The bristles are one solid block tapering
to a chisel edge.
Sizes: 2.5-6.5 cm wide brushes (1-2.5 inch), bristles 4.5-6.5 cm out of a 2.2-3.2 cm ferrule,
handles 11-16 cm; 18-25 cm overall, 30-125 g (decorating brushes, Harris/Purdy catalogue dimensions).
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.bending import loft_x
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    width = uniform(rng, 0.025, 0.065)
    t_bristle = float(np.clip(0.2 * width + uniform(rng, 0.004, 0.006), 0.009, 0.019))
    b_len = 0.035 + uniform(rng, 0.25, 0.45) * width
    t_tip = t_bristle * uniform(rng, 0.3, 0.45)
    f_len = uniform(rng, 0.022, 0.032)
    f_w = width + uniform(rng, 0.002, 0.004)
    f_t = t_bristle + uniform(rng, 0.002, 0.004)
    h_len = uniform(rng, 0.11, 0.16)
    beavertail = rng.random() < 0.6

    zc = f_t / 2                                    # the ferrule's flat face lies on the table
    ferrule = solids.prism_between(solids.rounded_rect(f_w, f_t, 0.4 * f_t), (0.0, 0, zc), (f_len, 0, zc), up=(0, 0, 1))
    # Bristles: from 8 mm inside the ferrule (so they are held there) to a chisel edge.
    bristles = loft_x([(f_len - 0.008, solids.rounded_rect(width, t_bristle, 0.3 * t_bristle)),
                       (f_len + 0.4 * b_len, solids.rounded_rect(1.01 * width, 0.9 * t_bristle, 0.3 * t_bristle)),
                       (f_len + b_len, solids.rounded_rect(1.03 * width, t_tip, 0.45 * t_tip))], zc)
    # Handle: stations along -x from 8 mm inside the ferrule (sections narrower than its inside).
    t_h = f_t * uniform(rng, 0.8, 0.92)
    neck_w = min(f_w - 0.004, uniform(rng, 0.014, 0.02))
    neck_t = min(f_t - 0.003, 0.75 * t_h)
    if beavertail:
        paddle_w = float(np.clip(uniform(rng, 0.5, 0.7) * width + 0.012, 0.026, 0.042))
        stations = [(-h_len, paddle_w * 0.55, t_h * 0.85), (-h_len + 0.012, paddle_w * 0.92, t_h),
                    (-0.55 * h_len, paddle_w, t_h), (-0.2 * h_len, neck_w * 0.85, neck_t),
                    (0.008, neck_w, neck_t)]
    else:
        grip_w = float(np.clip(uniform(rng, 0.3, 0.45) * width + 0.01, 0.016, 0.026))
        stations = [(-h_len, grip_w * 0.6, t_h * 0.75), (-h_len + 0.01, grip_w * 0.85, t_h * 0.95),
                    (-0.5 * h_len, grip_w, t_h), (-0.1 * h_len, neck_w, neck_t), (0.008, neck_w, neck_t)]
    handle = loft_x([(x, solids.rounded_rect(w, t, 0.45 * t)) for x, w, t in stations], zc)
    return Built(
        parts=[("handle", handle), ("ferrule", ferrule), ("bristles", bristles)],
        dims={"length": h_len + f_len + b_len, "width": width, "bristle_length": b_len, "bristle_thickness": t_bristle,
              "ferrule_length": f_len, "ferrule_width": f_w, "ferrule_thickness": f_t, "handle_length": h_len,
              "handle_thickness": t_h, "beavertail": float(beavertail)},
    )


SPEC = CategorySpec(
    name="paintbrush", display_name="paintbrush", parts=("handle", "ferrule", "bristles"),
    density=800.0, friction=0.8, build=build,      # beech handle; bristle block and tin ferrule modelled solid
    description="flat decorating paintbrush lying on its face",
)
