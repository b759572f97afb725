"""User input files: copied into the session atomically, finished on resume, bad part names and
duplicates refused before a session exists (issue #19)."""

import shutil

import pytest
import trimesh

from ovgrasp_studio import atomic
from ovgrasp_studio.cli import main
from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.pipeline.source import Source
from ovgrasp_studio.session import SessionStore


@pytest.fixture
def meshes(tmp_path):
    body, top = tmp_path / "block.stl", tmp_path / "top.stl"
    trimesh.creation.box((0.05, 0.06, 0.08)).export(body)
    part = trimesh.creation.box((0.05, 0.06, 0.01))
    part.apply_translation((0, 0, 0.035))
    part.export(top)
    return body, top


def test_a_killed_copy_leaves_no_part_file(tmp_path, monkeypatch):
    src = tmp_path / "big.bin"
    src.write_bytes(b"x" * (3 << 20))

    def killed(fsrc, fdst, length=0):
        fdst.write(fsrc.read(1 << 20))
        raise KeyboardInterrupt                      # what a kill looks like to the copy

    monkeypatch.setattr(shutil, "copyfileobj", killed)
    with pytest.raises(KeyboardInterrupt):
        atomic.copy_file(src, tmp_path / "out" / "big.bin")
    assert list((tmp_path / "out").iterdir()) == []


def test_resume_finishes_the_copies_a_killed_run_never_made(tmp_path, meshes):
    body, top = meshes
    source = Source.mesh(body, {"top": str(top)})
    store = SessionStore(tmp_path / "store")
    with store.create("pipeline", source.inputs, {}) as session:   # killed before copy_into finished
        pass
    with store.open(session.id, write=True) as session:
        resumed = Source.from_inputs(session.manifest["inputs"])
        assert resumed.copies_missing(session.path) == [str(body), str(top)]
        resumed.ensure_copies(session)
        obj = Source.from_inputs(session.manifest["inputs"]).object_model(session.path)
        assert "top" in obj.part_names                               # the parts are not dropped
    assert SessionStore(tmp_path / "store").open(session.id).manifest["inputs"]["parts_copy"] == {
        "top": "inputs/part-top.stl"}


def test_a_parts_copy_that_was_never_made_is_an_error_not_a_silent_drop(tmp_path, meshes):
    body, top = meshes
    source = Source.mesh(body, {"top": str(top)})
    with SessionStore(tmp_path / "store").create("pipeline", source.inputs, {}) as session:
        source.copy_into(session)
        del session.manifest["inputs"]["parts_copy"]                # killed between the two copies
        with pytest.raises(OvgraspError, match="never finished"):
            Source.from_inputs(session.manifest["inputs"]).object_model(session.path)
        top.write_bytes(b"changed since")
        with pytest.raises(OvgraspError, match="has changed"):
            Source.from_inputs(session.manifest["inputs"]).ensure_copies(session)


@pytest.mark.parametrize("parts, text", [
    (["a/b=top.stl"], "part name 'a/b'"),
    (["..=top.stl"], "part name '..'"),
    (["top=top.stl", "top=block.stl"], "given twice"),
])
def test_bad_or_duplicate_parts_are_refused_before_a_session_exists(tmp_path, meshes, parts, text, capsys,
                                                                     monkeypatch):
    monkeypatch.chdir(tmp_path)
    store = tmp_path / "store"
    argv = ["run", "--mesh", "block.stl", "--instruction", "grasp the block by its top", "--store", str(store)]
    for p in parts:
        argv += ["--part", p]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert text in err and "hint:" in err
    assert not store.exists() or [p for p in store.iterdir() if p.is_dir()] == []


def test_a_folder_passed_as_mesh_is_called_a_folder(tmp_path):
    with pytest.raises(InvalidInputError, match="is a folder"):
        Source.mesh(tmp_path)


def test_a_huge_sensor_cloud_is_refused_up_front(tmp_path, monkeypatch):
    """Not minutes of farthest-point sampling without a word (issue #19)."""
    import numpy as np

    from ovgrasp_studio.perception.cloud import PointCloud
    from ovgrasp_studio.perception.io import write_ply
    from ovgrasp_studio.pipeline import source

    path = tmp_path / "scan.ply"
    write_ply(path, PointCloud(points=np.random.default_rng(0).random((500, 3)).astype(np.float32)))
    monkeypatch.setattr(source, "MAX_CLOUD_POINTS", 499)
    with pytest.raises(InvalidInputError, match="holds 500 points; at most 499") as info:
        Source.points(path)
    assert "downsample" in info.value.hint
    monkeypatch.setattr(source, "MAX_CLOUD_POINTS", 500)
    assert Source.points(path).kind == "points"


def test_an_instruction_naming_another_object_is_refused_before_a_session_exists(tmp_path):
    from ovgrasp_studio.grounding.instruction import parse_instruction
    from ovgrasp_studio.pipeline.run import run_pipeline

    mug = Source.library("mug/003")
    mug.check_instruction(parse_instruction("grasp the mug by its handle"))
    with pytest.raises(InvalidInputError, match="asks for a bottle, but the scene holds mug/003") as info:
        run_pipeline(mug, "grasp the bottle by its neck", store_root=tmp_path / "s", progress=False)
    assert "name the mug" in info.value.hint
    assert not (tmp_path / "s").exists() or [p for p in (tmp_path / "s").iterdir() if p.is_dir()] == []


def test_an_object_word_the_vocabulary_does_not_know_may_name_the_object_in_view():
    """Open vocabulary: "the mallet" or "the teacup" (held-out words) may be the object in front of
    the camera, so they pass; a phrase that is no noun phrase ("dance with me") is still refused."""
    from ovgrasp_studio.grounding.instruction import parse_instruction

    Source.library("hammer/040").check_instruction(parse_instruction("seize the mallet near its shaft"))
    Source.library("mug/003").check_instruction(parse_instruction("please hand me the teacup"))
    with pytest.raises(InvalidInputError, match="asks for a dance with, but the scene holds mug/003"):
        Source.library("mug/003").check_instruction(parse_instruction("dance with me"))
