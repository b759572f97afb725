"""The tool and utensil categories (issue 17, library of >= 30): screwdriver, wrench, spoon, fork,
ladle, toothbrush, paintbrush, flashlight, dumbbell, rolling pin, axe.

Sizes and masses below are written from real products (the module docstrings name the sources),
not read off the generators."""

import time

import numpy as np
import pytest
from support.objects import measured
import trimesh

from ovgrasp_studio.grounding.vocabulary import VOCABULARY
from ovgrasp_studio.objects.procedural import SPECS, build_instance

TOOLS = ("screwdriver", "wrench", "spoon", "fork", "ladle", "toothbrush", "paintbrush", "flashlight", "dumbbell",
         "rolling_pin", "axe")
INDICES = (0, 20, 40, 59)
MIN_PART_AREA = 0.03
PANDA_OPENING = 0.08

# (lo, hi) in metres: "x", "y", "z" are bounding-box extents, other keys ObjectModel.meta["dims"].
SIZES = {
    "screwdriver": {"x": (0.16, 0.31), "y": (0.025, 0.045), "z": (0.025, 0.04), "handle_width": (0.026, 0.038),
                    "shaft_diameter": (0.005, 0.009)},
    "wrench": {"x": (0.12, 0.26), "z": (0.005, 0.011), "handle_thickness": (0.004, 0.007), "opening": (0.008, 0.022)},
    "spoon": {"x": (0.13, 0.21), "y": (0.027, 0.06), "z": (0.008, 0.017), "handle_thickness": (0.002, 0.0035)},
    "fork": {"x": (0.145, 0.21), "y": (0.017, 0.029), "z": (0.006, 0.02), "thickness": (0.002, 0.003),
             "tine_width": (0.0022, 0.005)},
    "ladle": {"x": (0.26, 0.36), "bowl_diameter": (0.07, 0.1), "bowl_depth": (0.025, 0.05), "z": (0.03, 0.07),
              "handle_thickness": (0.002, 0.004)},
    "toothbrush": {"x": (0.17, 0.20), "y": (0.01, 0.02), "z": (0.012, 0.02), "handle_width": (0.011, 0.015)},
    "paintbrush": {"x": (0.18, 0.28), "width": (0.025, 0.065), "z": (0.009, 0.025), "y": (0.026, 0.07)},
    "flashlight": {"x": (0.12, 0.25), "body_diameter": (0.022, 0.035), "head_width": (0.03, 0.057),
                   "z": (0.03, 0.062)},
    "dumbbell": {"x": (0.12, 0.24), "head_across_flats": (0.04, 0.07), "grip_diameter": (0.022, 0.033),
                 "grip_length": (0.08, 0.11)},
    "rolling_pin": {"x": (0.34, 0.52), "roller_diameter": (0.05, 0.065), "handle_diameter": (0.02, 0.032),
                    "roller_length": (0.2, 0.3)},
    "axe": {"x": (0.27, 0.42), "y": (0.1, 0.16), "z": (0.024, 0.036), "handle_width": (0.03, 0.038)},
}
MASS = {"screwdriver": (0.05, 0.2), "wrench": (0.03, 0.4), "spoon": (0.03, 0.1), "fork": (0.025, 0.08),
        "ladle": (0.15, 0.45), "toothbrush": (0.01, 0.025), "paintbrush": (0.02, 0.15), "flashlight": (0.08, 0.35),
        "dumbbell": (0.45, 3.3), "rolling_pin": (0.3, 1.0), "axe": (0.5, 1.2)}
# a dimension a Panda hand closes across (< 8 cm opening) for at least one part
GRASP_WIDTH = {"screwdriver": "handle_width", "wrench": "handle_width", "spoon": "handle_width",
               "fork": "head_width", "ladle": "handle_width", "toothbrush": "handle_width", "paintbrush": "width",
               "flashlight": "body_diameter", "dumbbell": "grip_diameter", "rolling_pin": "handle_diameter",
               "axe": "handle_width"}




def test_the_categories_are_registered():
    assert set(TOOLS) <= set(SPECS)


@pytest.mark.parametrize("category", TOOLS)
def test_instances_are_valid_solids_with_every_part(category):
    spec = SPECS[category]
    for index in INDICES:
        t0 = time.perf_counter()
        obj = build_instance(category, index)
        assert time.perf_counter() - t0 < 1.0, f"{obj.name} took too long to build"
        mesh = obj.mesh
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, obj.name
        assert len(trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(mesh.faces)))) == 1
        assert len(mesh.faces) <= 4000
        lo, hi = mesh.bounds
        assert abs(lo[2]) < 1e-8 and np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-8)
        area = mesh.area_faces
        share = np.bincount(obj.face_part, weights=area, minlength=len(spec.parts)) / area.sum()
        assert (share >= MIN_PART_AREA).all(), f"{obj.name}: part areas {dict(zip(spec.parts, share.round(3)))}"
        assert obj.part_names == spec.parts
        for key, (a, b) in SIZES[category].items():
            value = measured(obj, key)
            assert a - 1e-6 <= value <= b + 1e-6, f"{obj.name}: {key} = {value:.4f} outside [{a}, {b}]"
        m_lo, m_hi = MASS[category]
        assert m_lo <= obj.mass <= m_hi, f"{obj.name}: mass {obj.mass:.3f} kg outside [{m_lo}, {m_hi}]"
        assert measured(obj, GRASP_WIDTH[category]) < PANDA_OPENING
        assert 0.5 <= obj.friction <= 1.0


@pytest.mark.parametrize("category", TOOLS)
def test_same_name_same_mesh_and_instances_differ(category):
    a, b = build_instance(category, 7), build_instance(category, 7)
    assert a.mesh_hash == b.mesh_hash and (a.face_part == b.face_part).all()
    assert len({build_instance(category, i).mesh_hash for i in (7, 8, 9)}) == 3


def test_styles_vary_within_a_category():
    """A discrete style is drawn where real objects have one (>= 2 styles in 20 instances)."""
    style = {"screwdriver": "slotted", "wrench": "ring_end", "spoon": "round_bowl", "ladle": "hook",
             "toothbrush": "contoured", "paintbrush": "beavertail", "flashlight": "head_sides",
             "dumbbell": "head_sides", "rolling_pin": "handled", "fork": "tines"}
    for category, key in style.items():
        seen = {build_instance(category, i).meta["dims"][key] for i in range(20)}
        assert len(seen) >= 2, (category, key, seen)


def test_resting_supports():
    """Long objects lie flat; those whose ends differ in size touch the table at both ends."""
    for name in ("flashlight/000", "flashlight/041", "spoon/003", "ladle/005", "axe/002", "paintbrush/004"):
        category, index = name.split("/")
        obj = build_instance(category, int(index))
        v = obj.mesh.vertices
        low = v[v[:, 2] < 0.0015]
        span = low[:, 0].max() - low[:, 0].min()
        assert span > 0.5 * obj.mesh.extents[0], f"{name}: the table supports span only {span:.3f} m"
    # a dumbbell rests on its heads' facets and its grip floats above the table
    bell = build_instance("dumbbell", 3)
    grip = bell.mesh.vertices[np.unique(bell.mesh.faces[bell.face_part == bell.part_id("handle")])]
    assert grip[:, 2].min() > 0.005


@pytest.mark.parametrize("category", TOOLS)
def test_vocabulary_entry(category):
    entry = VOCABULARY[category]
    assert entry["display"] and len(entry["aliases"]) >= 3
    assert set(entry["parts"]) == set(SPECS[category].parts)
    for part, (display, aliases) in entry["parts"].items():
        assert display and len(aliases) >= 3 and part in aliases, (category, part)


@pytest.mark.slow
def test_every_part_gets_feasible_antipodal_grasps():
    """The dataset's antipodal sampler finds feasible Panda grasps on every part of one instance
    per category (both contacts on the part; hand clear of the table and the object)."""
    from ovgrasp_studio.datagen.antipodal import sample_antipodal

    for category in TOOLS:
        obj = build_instance(category, 0)
        cands = sample_antipodal(obj, 3000, np.random.default_rng(0))
        ids = obj.label_points(cands.contacts.reshape(-1, 3).astype(np.float64)).reshape(-1, 2)
        same = ids[ids[:, 0] == ids[:, 1], 0]
        counts = np.bincount(same, minlength=len(obj.part_names))
        assert (counts > 0).all(), f"{obj.name}: feasible candidates per part {dict(zip(obj.part_names, counts))}"
