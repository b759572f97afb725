"""User mesh import: formats, part labels, and a clear error for each bad input."""

import numpy as np
import pytest
import trimesh

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.objects.importer import import_mesh
from ovgrasp_studio.objects.library import load_object


@pytest.fixture(scope="module")
def mug():
    return load_object("mug/002")


@pytest.fixture
def mug_files(tmp_path, mug):
    mug.mesh.export(tmp_path / "mug.obj")
    for part in mug.part_names:
        mug.part_mesh(part).export(tmp_path / f"{part}.stl")
    return tmp_path


@pytest.mark.parametrize("suffix", ["obj", "stl", "glb", "ply"])
def test_formats_round_trip_in_object_frame(tmp_path, mug, suffix):
    moved = mug.mesh.copy()
    moved.apply_translation([0.3, -0.2, 0.1])
    moved.export(tmp_path / f"m.{suffix}")
    obj = import_mesh(tmp_path / f"m.{suffix}", name="my mug", category="mug")
    assert obj.name == "my mug" and obj.split == "user" and obj.part_names == ("body",)
    assert len(obj.mesh.faces) == len(mug.mesh.faces)
    np.testing.assert_allclose(obj.mesh.bounds, mug.mesh.bounds, atol=1e-6)
    assert obj.mesh.is_watertight and "note" not in obj.meta
    assert obj.mass == pytest.approx(mug.mesh.volume * 500.0, rel=1e-3)


def test_scale_and_up_axis(tmp_path, mug):
    mm_y_up = mug.mesh.copy()
    mm_y_up.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # z-up -> y-up
    mm_y_up.apply_scale(1000.0)
    mm_y_up.export(tmp_path / "mm.stl")
    obj = import_mesh(tmp_path / "mm.stl", scale=0.001, up_axis="y")
    np.testing.assert_allclose(obj.mesh.extents, mug.mesh.extents, atol=1e-6)


def test_part_meshes_label_faces(mug_files, mug):
    obj = import_mesh(mug_files / "mug.obj", parts={p: mug_files / f"{p}.stl" for p in mug.part_names})
    assert obj.part_names == mug.part_names
    assert (obj.face_part == mug.face_part).all()
    only_handle = import_mesh(mug_files / "mug.obj", parts={"handle": mug_files / "handle.stl"})
    assert only_handle.part_names == ("handle", "body")          # far faces go to the catch-all part
    agree = (only_handle.face_part == 0) == (mug.face_part == mug.part_id("handle"))
    assert agree.mean() > 0.99
    with_body = import_mesh(mug_files / "mug.obj", parts={"handle": mug_files / "handle.stl", "body": mug_files / "body.stl"})
    assert with_body.part_names == ("handle", "body", "rest")


def test_face_label_files(tmp_path, mug_files, mug):
    ids = tmp_path / "ids.npy"
    np.save(ids, mug.face_part.astype(np.int64))
    obj = import_mesh(mug_files / "mug.obj", face_labels=ids, part_names=mug.part_names)
    assert obj.part_names == mug.part_names and (obj.face_part == mug.face_part).all()
    names = tmp_path / "names.txt"
    names.write_text("\n".join(np.array(mug.part_names)[mug.face_part]) + "\n")
    obj = import_mesh(mug_files / "mug.obj", face_labels=names)
    assert set(obj.part_names) == set(mug.part_names)
    assert (np.array(obj.part_names)[obj.face_part] == np.array(mug.part_names)[mug.face_part]).all()
    default_names = import_mesh(mug_files / "mug.obj", face_labels=ids)
    assert default_names.part_names == ("part0", "part1", "part2")


def test_open_mesh_is_accepted_with_a_note(tmp_path, mug):
    # A sheet (open, no volume) cannot be repaired: accepted as is, with a note.
    sheet = trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0.05, 0.05, 0.0]], [[0, 1, 2], [1, 3, 2]])
    sheet.export(tmp_path / "sheet.ply")
    obj = import_mesh(tmp_path / "sheet.ply")
    assert not obj.meta["watertight"] and "not watertight" in obj.meta["note"]
    assert obj.mass == 0.2 and len(obj.mesh.faces) == 2
    # A mesh with a hole is kept open when repair is off ...
    holed = mug.mesh.submesh([np.arange(len(mug.mesh.faces) - 1)], append=True)
    holed.export(tmp_path / "holed.ply")
    kept = import_mesh(tmp_path / "holed.ply", repair=False)
    assert not kept.meta["watertight"] and "note" in kept.meta


def test_open_pieces_are_repaired_keeping_labels(tmp_path):
    # A cup-like box and a "handle" bar that is open at the end buried in the box.
    body = trimesh.creation.box((0.06, 0.06, 0.08))
    bar = trimesh.creation.box((0.05, 0.01, 0.01))
    bar.apply_translation([0.045, 0, 0])
    buried_end = np.flatnonzero(np.isclose(bar.triangles_center[:, 0], 0.02))
    bar = bar.submesh([np.setdiff1d(np.arange(len(bar.faces)), buried_end)], append=True)
    assert not bar.is_watertight
    scene = trimesh.util.concatenate([body, bar])
    scene.export(tmp_path / "two.obj")
    labels = ["body"] * len(body.faces) + ["handle"] * len(bar.faces)
    (tmp_path / "labels.txt").write_text("\n".join(labels))
    obj = import_mesh(tmp_path / "two.obj", face_labels=tmp_path / "labels.txt")
    assert obj.meta["watertight"] and "capped 1 holes" in obj.meta["repair"]
    assert obj.mesh.volume == pytest.approx(0.06 * 0.06 * 0.08 + 0.04 * 0.01 * 0.01, rel=1e-3)
    handle = obj.mesh.triangles_center[obj.face_part == obj.part_id("handle")]
    wall_x = obj.mesh.bounds[0, 0] + 0.06                       # the box's +x face, in the object frame
    assert len(handle) > 0 and handle[:, 0].min() > wall_x - 1e-6


def test_missing_file(tmp_path):
    with pytest.raises(NotFoundError, match="does not exist"):
        import_mesh(tmp_path / "nope.obj")


def test_text_file_renamed_obj(tmp_path):
    (tmp_path / "notes.obj").write_text("shopping list:\n- milk\n- eggs\n")
    with pytest.raises(InvalidInputError, match="no triangles"):
        import_mesh(tmp_path / "notes.obj")


def test_garbage_binary_glb(tmp_path):
    (tmp_path / "x.glb").write_bytes(b"\x00\x01garbage" * 50)
    with pytest.raises(InvalidInputError, match="x.glb"):
        import_mesh(tmp_path / "x.glb")


def test_empty_mesh(tmp_path):
    (tmp_path / "empty.obj").write_text("")
    (tmp_path / "points.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    for name in ("empty.obj", "points.obj"):
        with pytest.raises(InvalidInputError, match="no triangles"):
            import_mesh(tmp_path / name)


def test_unsupported_type(tmp_path):
    (tmp_path / "m.fbx").write_bytes(b"x")
    with pytest.raises(InvalidInputError, match="unsupported"):
        import_mesh(tmp_path / "m.fbx")


def test_absurd_scale_says_size_and_suggests_scale(mug_files):
    with pytest.raises(InvalidInputError) as big:
        import_mesh(mug_files / "mug.obj", scale=1000.0)
    assert "larger than 1 m" in big.value.message and "scale=1" in big.value.hint
    with pytest.raises(InvalidInputError) as small:
        import_mesh(mug_files / "mug.obj", scale=0.001)
    assert "smaller than 1 cm" in small.value.message and "m across" in small.value.message
    with pytest.raises(InvalidInputError, match="positive"):
        import_mesh(mug_files / "mug.obj", scale=-1)


def test_mm_mesh_gets_mm_suggestion(tmp_path, mug):
    mesh = mug.mesh.copy()
    mesh.apply_scale(1000.0)
    mesh.export(tmp_path / "mm.obj")
    with pytest.raises(InvalidInputError) as info:
        import_mesh(tmp_path / "mm.obj")
    assert "scale=0.001" in info.value.hint


def test_face_label_count_mismatch(tmp_path, mug_files, mug):
    np.save(tmp_path / "short.npy", np.zeros(len(mug.mesh.faces) - 1, dtype=np.int32))
    with pytest.raises(InvalidInputError, match=f"{len(mug.mesh.faces) - 1} labels but the mesh has {len(mug.mesh.faces)}"):
        import_mesh(mug_files / "mug.obj", face_labels=tmp_path / "short.npy")


def test_pickled_label_file_is_refused(tmp_path, mug_files, mug):
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}] * len(mug.mesh.faces), dtype=object), allow_pickle=True)
    with pytest.raises(InvalidInputError, match="plain .npy"):
        import_mesh(mug_files / "mug.obj", face_labels=tmp_path / "obj.npy")


def test_missing_label_file_and_both_label_sources(tmp_path, mug_files):
    with pytest.raises(NotFoundError):
        import_mesh(mug_files / "mug.obj", face_labels=tmp_path / "none.npy")
    with pytest.raises(InvalidInputError, match="not both"):
        import_mesh(mug_files / "mug.obj", parts={"handle": mug_files / "handle.stl"}, face_labels=tmp_path / "x.npy")


def test_part_mesh_far_from_the_object(tmp_path, mug_files):
    far = trimesh.creation.box((0.01, 0.01, 0.01))
    far.apply_translation([5.0, 5.0, 5.0])
    far.export(tmp_path / "far.stl")
    with pytest.raises(InvalidInputError, match="not near any face"):
        import_mesh(mug_files / "mug.obj", parts={"handle": mug_files / "handle.stl", "lid": tmp_path / "far.stl"})
