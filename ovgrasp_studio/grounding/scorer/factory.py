"""One entry point for every scorer backend, as open_clip's create_model does for CLIP models."""

from __future__ import annotations

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.scorer.base import Scorer

SCORER_NAMES = ("offline", "clip")


def make_scorer(name: str = "offline", checkpoint=None, **kwargs) -> Scorer:
    """offline: the bundled dual encoder (directory= its folder, default assets/scorer);
    clip: open_clip CLIP (model_name="ViT-B-32", pretrained=file | "local-dir:..." | hub tag, device, tau_s).

    ``checkpoint`` is one name for both: the offline scorer's folder (or its .safetensors file,
    with the .json beside it) or CLIP's ``pretrained``.
    """
    if name == "offline":
        from ovgrasp_studio.grounding.scorer.dual_encoder import DualEncoderScorer
        if checkpoint is not None:
            kwargs["directory"] = offline_directory(checkpoint)
        return DualEncoderScorer.load(**kwargs)
    if name == "clip":
        from ovgrasp_studio.grounding.scorer.clip_backend import ClipScorer
        if checkpoint is not None:
            kwargs["pretrained"] = checkpoint
        return ClipScorer(**kwargs)
    raise InvalidInputError(f"unknown scorer {name!r}", hint=f"choose one of: {', '.join(SCORER_NAMES)}")


def offline_directory(checkpoint):
    """The offline scorer's folder from ``checkpoint``: the folder itself, or its .safetensors file."""
    from pathlib import Path

    if checkpoint is None:
        return None
    path = Path(checkpoint)
    return path.parent if path.suffix == ".safetensors" else path


_DEFAULT: dict[str, Scorer] = {}


def default_scorer() -> Scorer:
    """A process-wide offline scorer (loaded once)."""
    if "offline" not in _DEFAULT:
        _DEFAULT["offline"] = make_scorer("offline")
    return _DEFAULT["offline"]
