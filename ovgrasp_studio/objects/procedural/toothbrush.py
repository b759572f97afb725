"""Toothbrush lying on its back, bristles up: a flat-backed handle along x, a neck and a head.

"head" is the brush end with its bristle block: people name that end the toothbrush's head
(bristles are an alias of it), and the tufts are soft, so a hand holds the head, not the
bristles alone. The body is the intersection of a plan outline (butt, grip, neck, oval head)
and a side profile (thick grip, thin neck and head) with a flat bottom, so it lies still.
Style: a straight handle or a contoured one with a thumb bulge; bristles trimmed flat or
angled. Sizes: 17-20 cm long, handles 1.1-1.5 cm wide and 0.8-1.2 cm thick, heads 2.5-3.2 x
1.0-1.4 cm with 0.9-1.2 cm bristles (manual toothbrushes, ISO 20126 and retail dimensions).
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def side_profile(xs, tops, width: float) -> m3.Manifold:
    """A solid with a flat bottom (z = 0) whose top follows (xs, tops), spanning y in +-width/2."""
    pts = [(xs[0], 0.0), *zip(xs, tops), (xs[-1], 0.0)]
    section = solids.polygon(pts)
    return m3.Manifold.extrude(section, width).rotate((90.0, 0.0, 0.0)).translate((0.0, width / 2, 0.0))


def build(rng: np.random.Generator) -> Built:
    length = uniform(rng, 0.17, 0.20)
    w_grip = uniform(rng, 0.011, 0.015)
    t_grip = uniform(rng, 0.008, 0.012)
    head_len = uniform(rng, 0.025, 0.032)
    w_head = uniform(rng, 0.010, 0.014)
    t_head = uniform(rng, 0.004, 0.006)
    neck_len = uniform(rng, 0.035, 0.05)
    w_neck = uniform(rng, 0.005, 0.007)
    bristle_h = uniform(rng, 0.009, 0.012)
    contoured = rng.random() < 0.5
    angled = rng.random() < 0.4

    x_head = length - head_len                      # head: x in [x_head, length]
    x_neck = x_head - neck_len
    r_butt = 0.45 * w_grip
    plan = [m3.CrossSection.circle(r_butt, 24).translate((r_butt, 0.0)),
            solids.polygon([(r_butt, -r_butt), (0.35 * x_neck, -w_grip / 2), (x_neck, -w_neck / 2),
                            (x_head + 0.004, -w_neck / 2), (x_head + 0.004, w_neck / 2), (x_neck, w_neck / 2),
                            (0.35 * x_neck, w_grip / 2), (r_butt, r_butt)]),
            solids.ellipse(head_len, w_head, 32).translate((x_head + head_len / 2, 0.0))]
    if contoured:                                   # a thumb bulge on the grip
        plan.append(solids.ellipse(0.045, w_grip * uniform(rng, 1.1, 1.25), 32).translate((0.45 * x_neck, 0.0)))
    outline = m3.CrossSection.batch_boolean(plan, m3.OpType.Add)
    t_neck = 0.9 * t_head
    xs = [-0.001, 0.01, 0.6 * x_neck, x_neck, x_head - 0.003, length + 0.001]
    tops = [0.75 * t_grip, t_grip, t_grip, t_neck, t_head, t_head]
    body = solids.slab(outline, 0.0, t_grip + 0.001) ^ side_profile(xs, tops, 0.05)

    # Bristle block: a rounded rectangle inside the head outline, sleeved 0.5 mm into the head.
    b_len, b_w = 0.85 * head_len, 0.8 * w_head
    block = solids.slab(solids.rounded_rect(b_len, b_w, 0.35 * b_w), t_head - 0.0005, bristle_h + 0.0005)
    block = block.translate((x_head + head_len / 2, 0.0, 0.0))
    if angled:                                      # trimmed higher towards the tip
        rise = uniform(rng, 0.002, 0.004)
        x0 = x_head + (head_len - b_len) / 2
        cut = side_profile([x0 - 0.001, x0 + b_len + 0.001],
                           [t_head + bristle_h - rise, t_head + bristle_h], 0.05)
        block = block ^ cut
    head, handle = body.split_by_plane((1.0, 0.0, 0.0), x_head)
    return Built(
        parts=[("handle", handle), ("head", head), ("head", block)],
        dims={"length": length, "handle_width": w_grip, "handle_thickness": t_grip, "head_length": head_len,
              "head_width": w_head, "bristle_height": bristle_h, "contoured": float(contoured),
              "angled_bristles": float(angled)},
        anchors={"bristles_top": (x_head + head_len / 2, 0.0, t_head + bristle_h)},
    )


SPEC = CategorySpec(
    name="toothbrush", display_name="toothbrush", parts=("handle", "head"),
    density=950.0, friction=0.8, build=build,      # polypropylene, nylon tufts (packed, ~75 % solid)
    description="manual toothbrush lying on its back",
)
