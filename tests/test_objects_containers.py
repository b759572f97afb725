"""The container categories (kettle ... spray bottle): watertight, one piece, every part a real
region, sizes and masses of real products, seeded, in the vocabulary; each part gets antipodal
grasps where a Panda hand can hold it (slow)."""

import numpy as np
import pytest
from support.objects import measured

from ovgrasp_studio.grounding.instruction import parse_instruction
from ovgrasp_studio.grounding.vocabulary import VOCABULARY
from ovgrasp_studio.objects.procedural import SPECS, build_instance
from ovgrasp_studio.objects.procedural import (bucket, kettle, pitcher, pot, saucepan, spray_bottle, teapot, tumbler,
                                               vase, watering_can, wineglass)

MODULES = {m.SPEC.name: m for m in (kettle, teapot, pitcher, pot, saucepan, tumbler, wineglass, vase, watering_can,
                                    bucket, spray_bottle)}
CATEGORIES = sorted(MODULES)
INDICES = (0, 20, 40, 59)
MIN_PART_AREA = 0.03

# Sizes of real products (module docstrings give the sources), (lo, hi) in metres. Keys: bbox
# axes "x", "y", "z", "xy_min" (narrower footprint side) or ObjectModel.meta["dims"] keys.
SIZES = {
    "kettle": {"body_diameter": (0.125, 0.19), "body_height": (0.11, 0.20), "z": (0.15, 0.30),
               "handle_thickness": (0.016, 0.022), "knob_diameter": (0.02, 0.035)},
    "teapot": {"body_diameter": (0.11, 0.16), "body_height": (0.09, 0.13), "z": (0.11, 0.19),
               "handle_thickness": (0.011, 0.016), "spout_length": (0.06, 0.115)},
    "pitcher": {"body_diameter": (0.09, 0.12), "z": (0.17, 0.24), "wall": (0.003, 0.0045),
                "handle_thickness": (0.014, 0.02)},
    "pot": {"body_diameter": (0.18, 0.26), "body_height": (0.09, 0.14), "x": (0.24, 0.35),
            "handle_thickness": (0.012, 0.022)},
    "saucepan": {"diameter": (0.14, 0.20), "height": (0.07, 0.12), "handle_length": (0.15, 0.21),
                 "handle_width": (0.018, 0.03), "x": (0.3, 0.41)},
    "tumbler": {"base_diameter": (0.056, 0.068), "rim_diameter": (0.056, 0.08), "z": (0.08, 0.14),
                "wall": (0.0025, 0.0035)},
    "wineglass": {"z": (0.16, 0.22), "bowl_diameter": (0.07, 0.09), "stem_diameter": (0.0095, 0.0121),
                  "foot_diameter": (0.065, 0.085)},
    "vase": {"z": (0.15, 0.30), "body_diameter": (0.09, 0.16), "neck_diameter": (0.036, 0.06),
             "rim_diameter": (0.05, 0.085)},
    "watering_can": {"tank_diameter": (0.11, 0.17), "tank_height": (0.13, 0.21), "spout_length": (0.2, 0.32),
                     "x": (0.25, 0.53), "handle_thickness": (0.018, 0.024)},
    "bucket": {"top_diameter": (0.19, 0.28), "height": (0.15, 0.25), "wire_diameter": (0.006, 0.0085),
               "grip_diameter": (0.024, 0.03), "z": (0.22, 0.37)},
    "spray_bottle": {"body_depth": (0.045, 0.07), "body_width": (0.06, 0.09), "z": (0.23, 0.31),
                     "collar_diameter": (0.028, 0.036), "trigger_width": (0.017, 0.022)},
}
MASS = {   # kg, real empty (or, for the spray bottle, partly full) products
    "kettle": (0.45, 1.0), "teapot": (0.4, 1.15), "pitcher": (0.45, 1.0), "pot": (0.55, 1.5), "saucepan": (0.6, 1.2),
    "tumbler": (0.12, 0.35), "wineglass": (0.15, 0.33), "vase": (0.18, 1.2), "watering_can": (0.2, 0.6),
    "bucket": (0.35, 0.8), "spray_bottle": (0.25, 0.55),
}
# What a Panda hand (8 cm opening) closes on in every instance.
GRASP_WIDTH = {"kettle": "handle_thickness", "teapot": "handle_thickness", "pitcher": "handle_thickness",
               "pot": "handle_thickness", "saucepan": "handle_width", "tumbler": "base_diameter",
               "wineglass": "stem_diameter", "vase": "neck_diameter", "watering_can": "handle_thickness",
               "bucket": "grip_diameter", "spray_bottle": "body_depth"}




def part_area_fractions(obj) -> np.ndarray:
    area = obj.mesh.area_faces
    return np.bincount(obj.face_part, weights=area, minlength=len(obj.part_names)) / area.sum()


@pytest.mark.parametrize("category", CATEGORIES)
def test_instances_are_one_watertight_solid_with_every_part(category):
    spec = SPECS[category]
    for index in INDICES:
        obj = build_instance(category, index)
        mesh = obj.mesh
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, obj.name
        assert len(mesh.split(only_watertight=False)) == 1, f"{obj.name} is not one connected piece"
        assert obj.part_names == spec.parts
        fractions = part_area_fractions(obj)
        small = {p: round(float(f), 4) for p, f in zip(spec.parts, fractions) if f < MIN_PART_AREA}
        assert not small, f"{obj.name}: parts under {MIN_PART_AREA:.0%} of the surface: {small}"
        assert len(mesh.faces) <= 4000
        lo, hi = mesh.bounds
        assert abs(lo[2]) < 1e-9 and np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9)
        for key, (a, b) in SIZES[category].items():
            value = measured(obj, key)
            assert a - 1e-6 <= value <= b + 1e-6, f"{obj.name}: {key} = {value:.4f} outside [{a}, {b}]"
        a, b = MASS[category]
        assert a <= obj.mass <= b, f"{obj.name}: mass {obj.mass:.3f} kg outside [{a}, {b}]"
        assert measured(obj, GRASP_WIDTH[category]) < 0.072        # the sampler's widest contact pair
        assert 0.5 <= obj.friction <= 1.0


def test_same_name_same_mesh_and_instances_differ():
    for category in CATEGORIES:
        a, b = build_instance(category, 7), build_instance(category, 7)
        assert a.mesh_hash == b.mesh_hash and (a.face_part == b.face_part).all()
        hashes = {build_instance(category, i).mesh_hash for i in INDICES}
        assert len(hashes) == len(INDICES), category


def test_styles_vary():
    """The discrete style choices all occur among the 60 instances."""
    for category, key in (("kettle", "electric"), ("pot", "loop_handles"), ("saucepan", "tube_handle"),
                          ("watering_can", "over_top_handle")):
        seen = {build_instance(category, i).meta["dims"][key] for i in range(0, 60, 3)}
        assert seen == {0.0, 1.0}, category
    depth_ratio = {round(build_instance("spray_bottle", i).meta["dims"]["body_depth"]
                         / build_instance("spray_bottle", i).meta["dims"]["body_width"], 3) == 1.0 for i in range(20)}
    assert depth_ratio == {True, False}                       # round and oval bottles


def test_labels_follow_geometry():
    k = build_instance("kettle", 1)                            # spout on -x, handle on +x (or over the top)
    centres = k.mesh.triangles_center
    assert centres[k.face_part == k.part_id("spout"), 0].mean() < -0.04
    lid = centres[k.face_part == k.part_id("lid")]
    assert lid[:, 2].min() > k.meta["dims"]["body_height"] - 0.01
    g = build_instance("wineglass", 3)
    z = g.mesh.triangles_center[:, 2]
    assert z[g.face_part == g.part_id("base")].max() < z[g.face_part == g.part_id("stem")].mean() \
        < z[g.face_part == g.part_id("bowl")].min() + 0.01
    s = build_instance("spray_bottle", 2)
    c = s.mesh.triangles_center
    trigger = c[s.face_part == s.part_id("trigger")]
    assert trigger[:, 0].min() > s.meta["dims"]["collar_diameter"] / 2 - 0.01   # in front of the collar
    p = build_instance("pitcher", 4)
    spout = p.mesh.triangles_center[p.face_part == p.part_id("spout")]
    assert spout[:, 0].max() < -0.02 and spout[:, 2].min() > 0.1                # the lip band on -x


def _signed_distance(mesh, points):
    import open3d as o3d
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    return scene.compute_signed_distance(o3d.core.Tensor(np.asarray(points, dtype=np.float32))).numpy()


@pytest.mark.parametrize("name", ["teapot/000", "teapot/040", "pitcher/000", "pitcher/059", "kettle/001",
                                  "watering_can/002"])
def test_loop_handles_pass_a_2cm_finger(name):
    category, index = name.split("/")
    obj = build_instance(category, int(index))
    cx, _, cz = obj.meta["anchors"]["handle_hole_center"]
    s = np.linspace(-0.01, 0.01, 11)
    finger = np.stack(np.meshgrid(s, np.linspace(-0.03, 0.03, 25), s, indexing="ij"), -1).reshape(-1, 3) + [cx, 0, cz]
    assert _signed_distance(obj.mesh, finger).min() > 0.0005
    assert obj.meta["anchors"]["handle_grip"][0] > cx + 0.01


def test_vocabulary_entries():
    for category in CATEGORIES:
        entry = VOCABULARY[category]
        assert len(entry["aliases"]) >= 3 and entry["display"]
        assert set(entry["parts"]) == set(SPECS[category].parts)
        for part, (display, aliases) in entry["parts"].items():
            assert display and len(aliases) >= 3, (category, part)
    assert "saucepan" not in VOCABULARY["pan"]["aliases"]
    for text, want in [("grasp the kettle by its spout", ("kettle", "spout")),
                       ("pick up the saucepan by the handle", ("saucepan", "handle")),
                       ("hold the wine glass by the stem", ("wineglass", "stem")),
                       ("grab the spray bottle's trigger", ("spray_bottle", "trigger")),
                       ("lift the bucket by its bail", ("bucket", "handle")),
                       ("take the watering can by the spout", ("watering_can", "spout")),
                       ("grasp the jug by the lip", ("pitcher", "spout")),
                       ("grasp the pot by the handle", ("pot", "handles")),
                       ("hold the tea pot at the knob", ("teapot", "lid")),
                       ("grasp the glass at the rim", ("tumbler", "rim")),
                       ("grasp the vase by its neck", ("vase", "neck"))]:
        t = parse_instruction(text)
        assert (t.object, t.part) == want, text


# One instance per category for the sampler check. A part a Panda hand cannot hold anywhere on
# that instance is named in its module's UNGRASPABLE_PARTS (with the reason in the docstring).
ANTIPODAL_INSTANCE = {"kettle": 1, "teapot": 0, "pitcher": 0, "pot": 0, "saucepan": 0, "tumbler": 0,
                      "wineglass": 1, "vase": 20, "watering_can": 0, "bucket": 0, "spray_bottle": 0}


@pytest.mark.slow
@pytest.mark.parametrize("category", CATEGORIES)
def test_every_part_gets_antipodal_grasps(category):
    from ovgrasp_studio.datagen.antipodal import sample_antipodal

    obj = build_instance(category, ANTIPODAL_INSTANCE[category])
    cands = sample_antipodal(obj, 3000, np.random.default_rng(0))
    labels = obj.label_points(cands.contacts.reshape(-1, 3).astype(np.float64)).reshape(-1, 2)
    ungraspable = set(getattr(MODULES[category], "UNGRASPABLE_PARTS", ()))
    for k, part in enumerate(obj.part_names):
        n = int(((labels[:, 0] == k) & (labels[:, 1] == k)).sum())
        if part not in ungraspable:
            assert n > 0, f"{obj.name}: no antipodal grasp has both contacts on the {part}"
