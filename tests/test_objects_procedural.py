"""Procedural categories: watertight, every part labelled, realistic sizes, seeded variety."""

import numpy as np
import pytest
from support.objects import measured

from ovgrasp_studio.objects.procedural import N_INSTANCES, SPECS, build_instance
from ovgrasp_studio.objects.procedural.assemble import union_with_labels
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.procedural import solids

PANDA_MAX_OPENING = 0.08

# Expected sizes, written from real objects (not from the generator's code): (lo, hi) in metres.
# Keys are either bbox axes "x", "y", "z", "xy_min" (narrower footprint side) or ObjectModel.meta["dims"] keys.
SIZES = {
    "bottle": {"xy_min": (0.055, 0.076), "z": (0.17, 0.31), "neck_diameter": (0.024, 0.033)},
    "bowl": {"xy_min": (0.12, 0.17), "z": (0.045, 0.08), "wall": (0.004, 0.006)},
    "box": {"xy_min": (0.04, 0.075), "z": (0.05, 0.11)},
    "mug": {"body_diameter": (0.07, 0.095), "z": (0.088, 0.11), "handle_thickness": (0.009, 0.012),
            "handle_hole_width": (0.024, 0.03), "handle_hole_height": (0.034, 0.05), "x": (0.1, 0.14)},
    "hammer": {"x": (0.2, 0.31), "handle_width": (0.022, 0.03), "handle_thickness": (0.022, 0.03),
               "head_length": (0.09, 0.13), "z": (0.025, 0.037)},
    "scissors": {"x": (0.1, 0.2), "z": (0.004, 0.01), "ring_inner_diameter": (0.016, 0.03)},
    "tshape": {"x": (0.1, 0.17), "y": (0.1, 0.16), "z": (0.02, 0.03), "stem_width": (0.016, 0.03)},
    "pan": {"diameter": (0.16, 0.25), "x": (0.3, 0.46), "handle_width": (0.022, 0.03), "z": (0.03, 0.11)},
    "spatula": {"x": (0.19, 0.33), "handle_width": (0.016, 0.024), "blade_width": (0.055, 0.085), "z": (0.012, 0.02)},
    "knife": {"x": (0.18, 0.34), "handle_width": (0.016, 0.024), "blade_thickness": (0.0015, 0.0025), "z": (0.012, 0.02)},
}
# The dimension a Panda hand closes on for each category (must be < 8 cm).
GRASP_WIDTH = {"bottle": "body_diameter", "box": "narrow_side", "mug": "handle_thickness", "hammer": "handle_width",
               "tshape": "stem_width", "pan": "handle_width", "spatula": "handle_width", "knife": "handle_width",
               "bowl": "wall", "scissors": "handle_thickness"}




def check_instance(obj):
    spec = SPECS[obj.category]
    assert obj.mesh.is_watertight and obj.mesh.is_winding_consistent and obj.mesh.volume > 0
    counts = np.bincount(obj.face_part, minlength=len(spec.parts))
    assert (counts > 0).all(), f"{obj.name}: a part has no faces {dict(zip(spec.parts, counts))}"
    assert len(obj.mesh.faces) <= 4000
    lo, hi = obj.mesh.bounds
    assert abs(lo[2]) < 1e-9 and np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9)
    for key, (a, b) in SIZES[obj.category].items():
        value = measured(obj, key)
        assert a - 1e-6 <= value <= b + 1e-6, f"{obj.name}: {key} = {value:.4f} outside [{a}, {b}]"
    assert measured(obj, GRASP_WIDTH[obj.category]) < PANDA_MAX_OPENING
    assert 0.01 < obj.mass < 1.0, f"{obj.name}: mass {obj.mass:.3f} kg"
    assert 0.8 <= obj.friction <= 1.0


@pytest.mark.parametrize("category", sorted(SIZES))   # the original ten; newer groups have their own files
def test_category_builds_with_all_parts(category):
    for index in (0, 17, 39, 40, 59):
        check_instance(build_instance(category, index))


@pytest.mark.slow
@pytest.mark.parametrize("category", sorted(SIZES))
def test_every_instance_is_valid_and_distinct(category):
    hashes = set()
    for index in range(N_INSTANCES):
        obj = build_instance(category, index)
        check_instance(obj)
        hashes.add(obj.mesh_hash)
    assert len(hashes) == N_INSTANCES


def test_same_name_same_mesh():
    for category in SPECS:
        a, b = build_instance(category, 5), build_instance(category, 5)
        assert a.mesh_hash == b.mesh_hash and (a.face_part == b.face_part).all()
        assert build_instance(category, 6).mesh_hash != a.mesh_hash


def test_labels_follow_geometry():
    mug = build_instance("mug", 3)
    centres = mug.mesh.triangles_center
    handle = centres[mug.face_part == mug.part_id("handle")]
    rim = centres[mug.face_part == mug.part_id("rim")]
    # Handle faces lie outside the cup's radius (+x side); rim faces are all near the top.
    assert handle[:, 0].min() > mug.meta["anchors"]["rim_center"][0] + 0.03
    assert rim[:, 2].min() > mug.mesh.bounds[1, 2] - 0.0125
    bottle = build_instance("bottle", 2)
    cap = bottle.mesh.triangles_center[bottle.face_part == bottle.part_id("cap")]
    assert cap[:, 2].min() > bottle.mesh.bounds[1, 2] - bottle.meta["dims"]["cap_height"] - 1e-6
    hammer = build_instance("hammer", 4)
    head_x = hammer.mesh.triangles_center[hammer.face_part == hammer.part_id("head"), 0]
    handle_x = hammer.mesh.triangles_center[hammer.face_part == hammer.part_id("handle"), 0]
    assert head_x.mean() > handle_x.mean() + 0.08


def test_display_names_and_split():
    assert SPECS["tshape"].display_name == "T-shaped part"
    assert [build_instance("knife", i).split for i in (19, 20, 39, 40)] == ["train", "val", "val", "test"]
    with pytest.raises(InvalidInputError):
        build_instance("knife", 60)


def test_union_rejects_disconnected_parts():
    a = solids.box((0.01, 0.01, 0.01), (0, 0, 0))
    b = solids.box((0.01, 0.01, 0.01), (0.05, 0, 0))
    with pytest.raises(InvalidInputError, match="connected"):
        union_with_labels([("a", a), ("b", b)], ("a", "b"))
    with pytest.raises(InvalidInputError, match="not one of"):
        union_with_labels([("c", a)], ("a", "b"))


def signed_distance(mesh, points):
    import open3d as o3d
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    return scene.compute_signed_distance(o3d.core.Tensor(np.asarray(points, dtype=np.float32))).numpy()


@pytest.mark.parametrize("index", [0, 13, 27, 39, 40, 52, 59])
def test_mug_hole_clears_a_2cm_finger(index):
    mug = build_instance("mug", index)
    cx, _, cz = mug.meta["anchors"]["handle_hole_center"]
    s = np.linspace(-0.01, 0.01, 11)
    finger = np.stack(np.meshgrid(s, np.linspace(-0.03, 0.03, 25), s, indexing="ij"), -1).reshape(-1, 3) + [cx, 0, cz]
    assert signed_distance(mug.mesh, finger).min() > 0.001      # outside the mesh by > 1 mm everywhere
    # ... and the finger really is in the hole: the grip bar is beyond it, the wall before it.
    assert mug.meta["anchors"]["handle_grip_bar"][0] > cx + 0.01
