"""Library API: listing, splits, names, determinism, packaged meshes."""

import subprocess
import sys

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.objects import packaged
from ovgrasp_studio.objects.library import ObjectInfo, categories, list_objects, load_object

CAT10 = {"bottle", "bowl", "box", "mug", "hammer", "scissors", "tshape", "pan", "spatula", "knife"}


def test_categories_and_parts():
    cats = categories()
    assert set(cats) >= CAT10
    assert cats["mug"] == ("handle", "body", "rim")
    assert cats["tshape"] == ("stem", "bar")
    assert set(categories(include_packaged=True)) >= CAT10


def test_listing_is_cheap_and_split_is_fixed(monkeypatch):
    from ovgrasp_studio.objects import library
    monkeypatch.setattr(library, "build_instance", lambda *a: pytest.fail("listing built a mesh"))
    infos = list_objects()
    assert all(isinstance(i, ObjectInfo) for i in infos)
    mugs = [i for i in list_objects(category="mug") if i.source == "procedural"]
    assert [i.name for i in mugs] == [f"mug/{k:03d}" for k in range(60)]
    assert [i.split for i in mugs] == ["train"] * 40 + ["test"] * 20
    assert len(list_objects(split="test")) == 20 * len(CAT10)
    assert {i.name for i in list_objects(category="box", split="train")} == {f"box/{k:03d}" for k in range(20)}
    assert len({i.name for i in infos}) == len(infos)


def test_bad_filters_raise():
    with pytest.raises(InvalidInputError, match="split"):
        list_objects(split="validation")
    with pytest.raises(NotFoundError, match="mug"):
        list_objects(category="mugg")


def test_loaded_object_matches_its_listing():
    obj = load_object("mug/041")
    assert obj.split == "test" and obj.category == "mug" and obj.source == "procedural"
    assert obj.part_names == categories()["mug"]
    assert load_object("mug/41") is obj          # canonical name, memoised


def test_determinism_across_processes():
    names = [f"{c}/007" for c in sorted(CAT10)]
    code = f"from ovgrasp_studio.objects.library import load_object as l; print(*[l(n).mesh_hash for n in {names!r}])"
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert other == [load_object(n).mesh_hash for n in names]


def test_instances_are_distinct():
    for category in sorted(CAT10):
        hashes = {load_object(f"{category}/{k:03d}").mesh_hash for k in range(0, 60, 6)}
        assert len(hashes) == 10


@pytest.mark.parametrize("bad, expect", [
    ("mgu/001", "mug/001"), ("mug/060", "mug/0"), ("packaged/pybulet_mug", "packaged/pybullet_mug"),
])
def test_unknown_names_suggest_close_ones(bad, expect):
    with pytest.raises(NotFoundError) as info:
        load_object(bad)
    assert expect in info.value.message
    assert "ovgrasp-studio objects list" in info.value.hint


def test_packaged_objects_listed_and_loadable():
    names = {i.name for i in list_objects(split="packaged")}
    assert {"packaged/pybullet_mug", "packaged/pybullet_duck"} <= names      # pybullet is a dependency
    for name in sorted(names):
        obj = load_object(name)
        assert obj.split == "packaged"
        lo, hi = obj.mesh.bounds
        assert abs(lo[2]) < 1e-9 and np.allclose((lo[:2] + hi[:2]) / 2, 0, atol=1e-9)
        assert 0.03 < obj.mesh.extents.max() < 0.3, f"{name} is not object-sized: {obj.mesh.extents}"
        counts = np.bincount(obj.face_part, minlength=len(obj.part_names))
        assert (counts > 0).all(), f"{name} has an unused part"
        assert 0.005 < obj.mass < 1.0


def test_packaged_mug_handle_is_labelled_from_collision_pieces():
    mug = load_object("packaged/pybullet_mug")
    handle = mug.mesh.triangles_center[mug.face_part == mug.part_id("handle")]
    body = mug.mesh.triangles_center[mug.face_part == mug.part_id("body")]
    # The handle sticks out along +y beyond the cup's 4.1 cm radius; body faces do not.
    cup_axis_y = mug.mesh.bounds[0, 1] + 0.041
    assert np.median(handle[:, 1] - cup_axis_y) > 0.045
    body_radius = np.hypot(body[:, 0], body[:, 1] - cup_axis_y)
    assert (body_radius < 0.0415).mean() > 0.97 and (body_radius < 0.045).all()   # slivers at the handle roots
    assert mug.mesh.is_watertight and "capped 2 holes" in mug.meta["repair"]


def test_missing_package_hides_its_entries(monkeypatch):
    real = packaged.package_root
    monkeypatch.setattr(packaged, "package_root", lambda p: None if p == "robosuite" else real(p))
    names = {i.name for i in list_objects(split="packaged")}
    assert "packaged/robosuite_can" not in names and "packaged/pybullet_mug" in names
    with pytest.raises(NotFoundError, match="robosuite"):
        packaged.load_packaged("packaged/robosuite_can")
