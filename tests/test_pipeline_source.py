import numpy as np
import pytest
import trimesh

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.pipeline.source import Source
from ovgrasp_studio.session import SessionStore


def test_a_user_mesh_is_kept_with_the_session_and_read_back_after_the_original_moves(tmp_path):
    mesh_path = tmp_path / "block.stl"
    trimesh.creation.box((0.05, 0.06, 0.08)).export(mesh_path)
    handle_path = tmp_path / "top.stl"
    top = trimesh.creation.box((0.05, 0.06, 0.01))
    top.apply_translation((0, 0, 0.035))
    top.export(handle_path)
    source = Source.mesh(mesh_path, {"top": str(handle_path)})
    with SessionStore(tmp_path / "store").create("pipeline", source.inputs, {}) as session:
        source.copy_into(session)
        mesh_path.unlink()
        handle_path.unlink()
        obj = Source.from_inputs(session.manifest["inputs"]).object_model(session.path)
        assert "top" in obj.part_names
        assert np.allclose(obj.mesh.extents, (0.05, 0.06, 0.08), atol=1e-6)
        with pytest.raises(NotFoundError):
            Source.from_inputs(session.manifest["inputs"]).object_model()   # the original is gone


def test_bad_sources_fail_before_any_session_exists(tmp_path):
    with pytest.raises(NotFoundError):
        Source.mesh(tmp_path / "missing.obj")
    with pytest.raises(NotFoundError):
        Source.library("mug/999")
    bad = tmp_path / "cloud.ply"
    bad.write_text("not a ply")
    with pytest.raises(InvalidInputError):
        Source.points(bad)
