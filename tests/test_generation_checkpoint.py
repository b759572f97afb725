"""Checkpoints: safetensors + JSON round trip, and clear errors for missing or mismatched files."""

import json

import numpy as np
import pytest
import torch

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.generation.checkpoint import (
    CHECKPOINT_FORMAT,
    default_checkpoint,
    load_checkpoint,
    load_generator,
    load_qgeo,
    read_checkpoint_info,
    save_checkpoint,
)
from ovgrasp_studio.generation.model import GraspDiffusionModel, tiny_generator_config
from ovgrasp_studio.generation.qgeo import QGeo, QGeoConfig


@pytest.fixture
def generator_file(tmp_path):
    torch.manual_seed(0)
    model = GraspDiffusionModel(tiny_generator_config()).eval()
    path = save_checkpoint(tmp_path / "gen.safetensors", model, data_version="toy-1", training={"steps": 3})
    return model, path


def test_generator_round_trip_gives_identical_outputs(generator_file):
    model, path = generator_file
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["format_version"] == CHECKPOINT_FORMAT and meta["kind"] == "generator"
    assert meta["data_version"] == "toy-1" and meta["training"] == {"steps": 3}
    assert meta["config"]["scale_m"] == 0.1 and meta["config"]["denoiser"]["width"] == 64
    loaded, info = load_checkpoint(path, "generator")
    assert info.config == model.config and not loaded.training
    cloud = torch.randn(1, 256, 3) * 0.4
    poses = torch.eye(4).repeat(1, 5, 1, 1)
    with torch.no_grad():
        assert torch.equal(model(cloud, poses, torch.tensor([0.3])), loaded(cloud, poses, torch.tensor([0.3])))
    assert isinstance(load_generator(path), GraspDiffusionModel)


def test_qgeo_round_trip(tmp_path):
    torch.manual_seed(0)
    model = QGeo(QGeoConfig(num_local_points=32, point_mlp=(16, 32), head_mlp=(32,))).eval()
    path = save_checkpoint(tmp_path / "q", model, data_version="toy-1")
    assert path.suffix == ".safetensors" and path.with_suffix(".json").is_file()
    loaded = load_qgeo(path)
    x, f = torch.randn(4, 32, 3), torch.randn(4, 7)
    with torch.no_grad():
        assert torch.equal(model(x, f), loaded(x, f))


def test_missing_checkpoint_says_how_to_get_it(tmp_path):
    with pytest.raises(NotFoundError) as err:
        load_generator(tmp_path / "nothing.safetensors")
    assert "ovgrasp-studio train generator" in err.value.hint
    with pytest.raises(NotFoundError) as err:
        load_qgeo(tmp_path / "nothing.safetensors")
    assert "ovgrasp-studio train discriminator" in err.value.hint
    assert default_checkpoint("qgeo").name == "qgeo.safetensors"


def test_weights_file_missing_beside_its_json(generator_file):
    _, path = generator_file
    path.unlink()
    with pytest.raises(NotFoundError):
        load_generator(path)


def test_config_that_does_not_fit_the_weights_is_refused(generator_file):
    _, path = generator_file
    meta_path = path.with_suffix(".json")
    meta = json.loads(meta_path.read_text())
    meta["config"]["denoiser"]["width"] = 96
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(InvalidInputError, match="does not fit the architecture") as err:
        load_generator(path)
    assert "retrain" in err.value.hint


@pytest.mark.parametrize("edit, match", [
    (lambda m: m.update(format_version=99), "checkpoint format"),
    (lambda m: m.update(kind="qgeo"), "holds a 'qgeo' model"),
    (lambda m: m["config"].update(colour="red"), "unknown keys"),
    (lambda m: m.update(weights_sha256="0" * 64), "sha256"),
])
def test_mismatched_metadata_is_refused(generator_file, edit, match):
    _, path = generator_file
    meta_path = path.with_suffix(".json")
    meta = json.loads(meta_path.read_text())
    edit(meta)
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(InvalidInputError, match=match):
        load_generator(path)


def test_corrupt_weights_are_refused(generator_file):
    _, path = generator_file
    path.write_bytes(b"not safetensors")
    with pytest.raises(InvalidInputError):
        load_generator(path)


def test_info_is_readable_without_weights(generator_file):
    model, path = generator_file
    info = read_checkpoint_info(path, "generator")
    assert info.config.encoder == model.config.encoder and info.data_version == "toy-1"
    assert np.isclose(info.config.schedule.sigma_r_max, 2.0)


def test_a_registry_loads_the_weights_it_was_given(generator_file, tmp_path):
    from ovgrasp_studio.pipeline.models import ModelRegistry

    model, path = generator_file
    registry = ModelRegistry(generator=path)
    loaded = registry.generator()
    assert loaded.config == model.config and registry.generator() is loaded       # loaded once
    assert ModelRegistry().generator().config != model.config                      # the shipped weights
    with pytest.raises(NotFoundError):
        ModelRegistry(qgeo=tmp_path / "missing.safetensors").qgeo()
