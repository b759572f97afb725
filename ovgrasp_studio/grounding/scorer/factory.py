"""One entry point for every scorer backend, as open_clip's create_model does for CLIP models."""

from __future__ import annotations

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.scorer.base import Scorer

SCORER_NAMES = ("offline", "clip")


def make_scorer(name: str = "offline", **kwargs) -> Scorer:
    """offline: the bundled dual encoder (kwargs: directory=folder with its weights);
    clip: open_clip CLIP (kwargs: model_name="ViT-B-32", pretrained=file | "local-dir:..." | hub tag, device, tau_s)."""
    if name == "offline":
        from ovgrasp_studio.grounding.scorer.dual_encoder import DualEncoderScorer
        return DualEncoderScorer.load(**kwargs)
    if name == "clip":
        from ovgrasp_studio.grounding.scorer.clip_backend import ClipScorer
        return ClipScorer(**kwargs)
    raise InvalidInputError(f"unknown scorer {name!r}", hint=f"choose one of: {', '.join(SCORER_NAMES)}")


_DEFAULT: dict[str, Scorer] = {}


def default_scorer() -> Scorer:
    """A process-wide offline scorer (loaded once)."""
    if "offline" not in _DEFAULT:
        _DEFAULT["offline"] = make_scorer("offline")
    return _DEFAULT["offline"]
