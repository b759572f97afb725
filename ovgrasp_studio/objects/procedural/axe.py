"""Hatchet lying on its side: a curved oval handle along x, a steel head at +x with its blade along +y.

The head is a plan outline (poll behind the handle, cheeks flaring to a curved bit with a
beard and a toe) intersected with a wedge (full thickness around the eye, thinning to a
3 mm edge), so "head" includes the blade. The handle runs into the eye, curves gently in the
table's plane and ends in a swelled knob; the head's cheek and the knob rest on the table.
One density for the object: the steel head gets too little of the mass and the handle too
much (as the hammer's), so the centre of mass lies nearer the handle than on a real hatchet.
Sizes: 28-40 cm long, heads 13-17 cm from poll to edge with 7-11 cm bits, handles 3-3.8 cm
wide and 2-2.6 cm thick; 0.55-1.1 kg (camp hatchets, e.g. Fiskars/Gransfors catalogue dimensions).
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np
from scipy.interpolate import PchipInterpolator

from ovgrasp_studio.objects.procedural import solids
from ovgrasp_studio.objects.procedural.bending import loft_x
from ovgrasp_studio.objects.procedural.spec import Built, CategorySpec, uniform


def build(rng: np.random.Generator) -> Built:
    h_len = uniform(rng, 0.27, 0.38)                # handle, knob to the top of the head
    w = uniform(rng, 0.03, 0.038)                   # handle width (in the blade's plane, y)
    t = uniform(rng, 0.02, 0.026)                   # handle thickness (z)
    t_eye = t + uniform(rng, 0.005, 0.009)          # the head is thicker than the handle it holds
    eye_h = uniform(rng, 0.04, 0.055)               # head height at the eye (along x)
    poll = w / 2 + uniform(rng, 0.008, 0.016)       # head behind the handle's centre line
    reach = uniform(rng, 0.08, 0.11)                # handle centre -> cutting edge (y)
    bit = uniform(rng, 0.07, 0.11)                  # edge length (x)
    beard = uniform(rng, 0.3, 0.6)                  # share of the bit that hangs below the eye
    bow = uniform(rng, 0.0, 0.012)                  # handle curve (in the table's plane)

    zc = t_eye / 2
    x_top = h_len                                   # the head's top face
    x_eye = x_top - eye_h
    # Head plan (x, y): poll block around the eye, a concave top line and a concave beard
    # flaring to a convex edge at y = reach.
    toe_x = x_top + (1 - beard) * (bit - eye_h)
    heel_x = x_eye - beard * (bit - eye_h)
    edge = [(heel_x + (toe_x - heel_x) * s, reach + 0.006 * np.sin(np.pi * s)) for s in np.linspace(0, 1, 9)]
    y_cheek = w / 2 + 0.008

    def bezier(p0, p1, p2, n=7):
        s = np.linspace(0.0, 1.0, n)[1:-1, None]
        return [tuple(p) for p in (1 - s) ** 2 * np.asarray(p0) + 2 * s * (1 - s) * np.asarray(p1) + s**2 * np.asarray(p2)]

    top = bezier((x_top, y_cheek), (x_top, 0.65 * reach), (toe_x, reach))
    bottom = bezier((heel_x, reach), (x_eye, 0.7 * reach), (x_eye, y_cheek))
    plan = solids.polygon([(x_eye, -poll), (x_top, -poll), (x_top, y_cheek), *top, *edge[::-1], *bottom,
                           (x_eye, y_cheek)])
    plan = plan.offset(0.002, m3.JoinType.Round, circular_segments=16).offset(-0.002, m3.JoinType.Round,
                                                                            circular_segments=16).simplify(1e-5)
    t_edge = 0.003
    # the wedge overshoots the slab's faces around the eye by 1 mm (no coplanar faces to intersect)
    h = t_eye / 2 + 0.001
    wedge = solids.polygon([(-poll - 0.01, -h), (y_cheek, -h), (reach + 0.01, -t_edge / 2),
                            (reach + 0.01, t_edge / 2), (y_cheek, h), (-poll - 0.01, h)])
    span = (heel_x - 0.01, toe_x + 0.01)
    wedge_solid = m3.Manifold.extrude(wedge, span[1] - span[0])      # section (y, z), extruded along x:
    wedge_solid = wedge_solid.transform(np.array([[0.0, 0.0, 1.0, span[0]], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, zc]]))
    head = solids.slab(plan, 0.0, t_eye) ^ wedge_solid

    # Handle: oval sections from the knob (x = 0) to 2 mm below the head's top, each moved along
    # y by the handle's curve (stations 2 cm apart: the curve is gentle).
    t_knob = t_eye - 0.001
    key_x = [0.0, 0.012, 0.05, 0.6 * h_len, x_eye - 0.02, x_top - 0.002]
    key_w = [w * 1.0, w * 1.25, w, 0.92 * w, w * 1.05, 0.95 * w]
    key_t = [t_knob * 0.85, t_knob, t, 0.95 * t, t, 0.95 * t]
    curve = PchipInterpolator([0.0, 0.45 * h_len, x_eye - 0.03, x_top], [0.0, -bow, 0.0, 0.0])
    xs = sorted(set(key_x) | set(np.arange(0.07, x_eye - 0.03, 0.02).round(6)))
    stations = [(x, solids.ellipse(float(np.interp(x, key_x, key_w)), float(np.interp(x, key_x, key_t)), 16),
                 float(curve(x))) for x in xs]
    handle = loft_x(stations, zc)
    return Built(
        parts=[("handle", handle), ("head", head)],
        dims={"length": x_top, "handle_width": w, "handle_thickness": t, "head_thickness": t_eye,
              "head_reach": reach + poll, "bit_length": bit, "eye_height": eye_h, "handle_bow": bow},
    )


SPEC = CategorySpec(
    name="axe", display_name="axe", parts=("handle", "head"),
    density=2600.0, friction=0.8, build=build,     # steel head on a hickory handle, averaged
    description="hatchet lying on its side",
)
