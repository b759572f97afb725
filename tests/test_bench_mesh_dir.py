"""bench/mesh_dir.py: a folder of the user's meshes for the real suite, and its bad inputs."""

from __future__ import annotations

import os

import pytest
import trimesh

from ovgrasp_studio.bench.mesh_dir import read_mesh_dir
from ovgrasp_studio.errors import InvalidInputError, NotFoundError


def _object(folder, handle: bool = True, settings: str | None = None):
    (folder / "parts").mkdir(parents=True)
    body = trimesh.creation.cylinder(radius=0.05, height=0.12)
    grip = trimesh.creation.box(extents=(0.03, 0.02, 0.07)).apply_translation((0.06, 0, 0))
    trimesh.util.concatenate([body, grip]).export(folder / "mesh.stl")
    if handle:
        grip.export(folder / "parts" / "handle.stl")
    if settings is not None:
        (folder / "object.json").write_text(settings)


def test_each_sub_folder_is_an_object_with_its_category_scale_and_parts(tmp_path):
    _object(tmp_path / "kettle_01")
    _object(tmp_path / "mallet-7", handle=False, settings='{"category": "Hammer", "scale": 1.0}')
    kettle, mallet = read_mesh_dir(tmp_path)
    assert (kettle.name, kettle.category, mallet.name, mallet.category) == ("kettle_01", "kettle", "mallet-7", "hammer")
    assert kettle.parts == ("handle", "body") and set(kettle.source_args()["parts"]) == {"handle"}
    assert mallet.parts and not mallet.part_files


@pytest.mark.parametrize("settings, text", [('{"category": "kettle", "colour": "red"}', "only 'category' and 'scale'"),
                                            ('{"scale": -1}', "positive number"),
                                            ('{"scale": true}', "positive number"),
                                            ('{"category": ""}', "must be a word"),
                                            ("not json", "not JSON"),
                                            ('["kettle"]', "only 'category' and 'scale'")])
def test_a_bad_object_json_is_a_clear_error(tmp_path, settings, text):
    _object(tmp_path / "kettle", settings=settings)
    with pytest.raises(InvalidInputError, match=text):
        read_mesh_dir(tmp_path)


def test_a_missing_folder_an_empty_one_two_meshes_or_a_link_are_refused(tmp_path):
    with pytest.raises(NotFoundError, match="no mesh folder"):
        read_mesh_dir(tmp_path / "nowhere")
    with pytest.raises(InvalidInputError, match="no object folder"):
        read_mesh_dir(tmp_path)
    _object(tmp_path / "kettle")
    (tmp_path / "kettle" / "mesh.obj").write_text((tmp_path / "kettle" / "mesh.stl").read_bytes().decode("latin-1"))
    with pytest.raises(InvalidInputError, match="2 files named mesh"):
        read_mesh_dir(tmp_path)
    (tmp_path / "kettle" / "mesh.obj").unlink()
    elsewhere = tmp_path.parent / f"{tmp_path.name}-outside"
    _object(elsewhere)
    os.symlink(elsewhere, tmp_path / "linked")
    with pytest.raises(InvalidInputError, match="is a link"):
        read_mesh_dir(tmp_path)
    (tmp_path / "linked").unlink()
    os.symlink(elsewhere / "parts" / "handle.stl", tmp_path / "kettle" / "parts" / "spout.stl")
    with pytest.raises(InvalidInputError, match="is a link"):
        read_mesh_dir(tmp_path)


def test_a_mesh_of_the_wrong_size_says_which_object(tmp_path):
    _object(tmp_path / "kettle", settings='{"scale": 100}')
    with pytest.raises(InvalidInputError, match="^kettle: .*graspable"):
        read_mesh_dir(tmp_path)
