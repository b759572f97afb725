"""Checkpoints: weights as safetensors, beside a JSON file that can rebuild the model.

``<name>.safetensors`` holds the state dict (nothing is unpickled on load). ``<name>.json``:

    format_version   CHECKPOINT_FORMAT; another number is refused
    kind             "generator" | "qgeo"
    config           the architecture / schedule / normalisation dataclass, as a dict
    data_version     the training-data version the weights were fitted on
    weights_sha256   of the .safetensors file: a JSON beside foreign weights is caught
    training         free-form record (steps, final loss, seconds, seed)

The shipped weights live in ``ovgrasp_studio/assets/models/``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load as load_safetensors
from safetensors.torch import save as save_safetensors
from torch import nn

from ovgrasp_studio.atomic import write_bytes, write_json
from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.configs import from_dict as config_from_dict, to_dict as config_to_dict
from ovgrasp_studio.generation.model import GeneratorConfig, GraspDiffusionModel, parameter_count
from ovgrasp_studio.generation.qgeo import QGeo, QGeoConfig
from ovgrasp_studio.paths import ASSETS_DIR

CHECKPOINT_FORMAT = 1
MODELS_DIR = ASSETS_DIR / "models"
_KINDS = {"generator": (GraspDiffusionModel, GeneratorConfig), "qgeo": (QGeo, QGeoConfig)}
_TRAIN_COMMAND = {"generator": "ovgrasp-studio train generator", "qgeo": "ovgrasp-studio train discriminator"}


def default_checkpoint(kind: str) -> Path:
    """Where the shipped weights of ``kind`` ("generator" | "qgeo") live."""
    _check_kind(kind)
    return MODELS_DIR / f"{kind}.safetensors"


@dataclass(frozen=True)
class CheckpointInfo:
    kind: str
    config: GeneratorConfig | QGeoConfig
    data_version: str
    weights_sha256: str
    training: dict


def _check_kind(kind: str) -> None:
    if kind not in _KINDS:
        raise InvalidInputError(f"unknown model kind {kind!r}", f"use one of {sorted(_KINDS)}")


def _kind_of(model: nn.Module) -> str:
    for kind, (cls, _) in _KINDS.items():
        if isinstance(model, cls):
            return kind
    raise InvalidInputError(f"cannot checkpoint a {type(model).__name__}", "pass a GraspDiffusionModel or a QGeo")


def _paths(path) -> tuple[Path, Path]:
    path = Path(path)
    weights = path if path.suffix == ".safetensors" else path.with_suffix(".safetensors")
    return weights, weights.with_suffix(".json")


def save_checkpoint(path, model: nn.Module, *, data_version: str, training: dict | None = None) -> Path:
    """Write ``path`` (.safetensors) and its .json atomically; returns the weights path."""
    kind = _kind_of(model)
    weights_path, meta_path = _paths(path)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    blob = save_safetensors(state, metadata={"kind": kind, "format_version": str(CHECKPOINT_FORMAT)})
    meta = {
        "format_version": CHECKPOINT_FORMAT,
        "kind": kind,
        "config": config_to_dict(model.config),
        "data_version": str(data_version),
        "weights_sha256": hashlib.sha256(blob).hexdigest(),
        "parameters": parameter_count(model),
        "training": training or {},
    }
    write_bytes(weights_path, blob)
    write_json(meta_path, meta)
    return weights_path


def _missing(kind: str, path: Path) -> NotFoundError:
    return NotFoundError(
        f"no {kind} checkpoint at {path}",
        f"a fresh clone ships it in {MODELS_DIR} (restore it with git), or retrain it with "
        f"`{_TRAIN_COMMAND[kind]}` on the output of `ovgrasp-studio datagen`",
    )


def read_checkpoint_info(path, kind: str) -> CheckpointInfo:
    """Read and check the JSON beside ``path`` without loading the weights."""
    _check_kind(kind)
    weights_path, meta_path = _paths(path)
    if not meta_path.is_file():
        raise _missing(kind, meta_path)
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"{meta_path} is not valid JSON: {exc}",
                                f"restore it with git or retrain with `{_TRAIN_COMMAND[kind]}`") from exc
    if meta.get("format_version") != CHECKPOINT_FORMAT:
        raise InvalidInputError(
            f"{meta_path} has checkpoint format {meta.get('format_version')!r}; this version reads {CHECKPOINT_FORMAT}",
            f"retrain with `{_TRAIN_COMMAND[kind]}` or use the ovgrasp-studio version that wrote it")
    if meta.get("kind") != kind:
        raise InvalidInputError(f"{meta_path} holds a {meta.get('kind')!r} model, not a {kind!r} one",
                                f"pass the {kind} checkpoint (default {default_checkpoint(kind)})")
    config = config_from_dict(_KINDS[kind][1], meta.get("config", {}), f"{meta_path.name}: config")
    return CheckpointInfo(kind=kind, config=config, data_version=str(meta.get("data_version", "")),
                          weights_sha256=str(meta.get("weights_sha256", "")), training=meta.get("training", {}))


def load_checkpoint(path, kind: str) -> tuple[nn.Module, CheckpointInfo]:
    """Rebuild the model from the JSON and load the safetensors weights into it (eval mode)."""
    info = read_checkpoint_info(path, kind)
    weights_path, _ = _paths(path)
    if not weights_path.is_file():
        raise _missing(kind, weights_path)
    blob = weights_path.read_bytes()
    if hashlib.sha256(blob).hexdigest() != info.weights_sha256:
        raise InvalidInputError(f"{weights_path} does not match the sha256 recorded in its .json",
                                "the two files come from different trainings: restore both from git or retrain")
    try:
        state = load_safetensors(blob)
    except SafetensorError as exc:
        raise InvalidInputError(f"{weights_path} is not a readable safetensors file: {exc}",
                                f"restore it with git or retrain with `{_TRAIN_COMMAND[kind]}`") from exc
    model = _KINDS[kind][0](info.config)
    _load_state(model, state, weights_path, kind)
    return model.eval(), info


def _load_state(model: nn.Module, state: dict[str, torch.Tensor], path: Path, kind: str) -> None:
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    wrong = sorted(k for k in set(expected) & set(state) if expected[k].shape != state[k].shape)
    if missing or unexpected or wrong:
        detail = "; ".join(filter(None, [
            f"missing {missing[:3]}{'...' if len(missing) > 3 else ''}" if missing else "",
            f"unexpected {unexpected[:3]}{'...' if len(unexpected) > 3 else ''}" if unexpected else "",
            ", ".join(f"{k} is {tuple(state[k].shape)} but the config builds {tuple(expected[k].shape)}"
                      for k in wrong[:3]),
        ]))
        raise InvalidInputError(f"{path} does not fit the architecture in its config: {detail}",
                                f"the weights and config disagree: retrain with `{_TRAIN_COMMAND[kind]}`")
    model.load_state_dict(state)


def load_generator(path=None) -> GraspDiffusionModel:
    """The generator at ``path`` (default: the shipped weights)."""
    return load_checkpoint(path or default_checkpoint("generator"), "generator")[0]


def load_qgeo(path=None) -> QGeo:
    """Q_geo at ``path`` (default: the shipped weights)."""
    return load_checkpoint(path or default_checkpoint("qgeo"), "qgeo")[0]
