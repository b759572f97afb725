"""open_clip CLIP, the paper's scorer: any open_clip model name with user-supplied weights.

``pretrained`` may be
- a local checkpoint file (.pt / .pth / .bin / .safetensors): a state dict, loaded by open_clip
  with ``torch.load(weights_only=True)`` or safetensors (never unpickled);
- ``"local-dir:/folder"``: a folder with ``open_clip_config.json`` and its weights (open_clip's
  own scheme; the model name is then taken from the folder);
- a hub tag ("openai", "laion2b_s34b_b79k", ...) on a machine with internet: only then is
  HF_HUB_OFFLINE left alone; otherwise it is set to 1 *before* open_clip is imported, since a
  hub lookup here retries for ~47 s before failing (facts.md);
- None: random initialisation (tests; scores are then meaningless).

Crops: the mask box + 10 % margin with grey (CLIP's mean colour) outside the mask, resized
straight to the tower's input size and normalised with the model's own mean/std.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.grounding.scorer.base import check_image_masks, check_phrases, cosine_scores
from ovgrasp_studio.grounding.scorer.crops import CropSpec, masked_crops

CHECKPOINT_SUFFIXES = (".pt", ".pth", ".bin", ".safetensors")
CLIP_HINT = ("pass pretrained=<path to a .pt/.bin/.safetensors state dict> or 'local-dir:<folder>' "
             "(see docs/scorer.md), or use the offline default make_scorer('offline')")
# Uncalibrated starting point for real CLIP weights: ViT-B/32 cosines of a crop with its right
# phrase are typically ~0.25-0.35 and with unrelated text ~0.15-0.2; choose tau_s on the
# validation objects (020-039) before relying on it (there is no calibration helper yet).
CLIP_DEFAULT_TAU_S = 0.2
CLIP_MEAN_GREY = (122, 116, 104)      # OPENAI_DATASET_MEAN × 255


def import_open_clip(offline: bool = True):
    """Import open_clip, with HF_HUB_OFFLINE=1 set first unless a hub tag is wanted."""
    from ovgrasp_studio.grounding.scorer.triton_guard import block_triton_after_mujoco

    if offline and "open_clip" not in sys.modules:
        os.environ.setdefault("HF_HUB_OFFLINE", "1")
    block_triton_after_mujoco()
    try:
        import open_clip
    except ImportError:
        raise NotFoundError("open_clip is not installed", hint="pip install open_clip_torch") from None
    return open_clip


def resolve_pretrained(model_name: str, pretrained) -> tuple[str, str | None, str]:
    """(model name for open_clip, pretrained argument, kind) with kind ∈ none | file | local-dir | hub."""
    if pretrained is None:
        return model_name, None, "none"
    text = str(pretrained)
    if text.startswith("local-dir:"):
        folder = Path(text[len("local-dir:"):]).expanduser()
        if not folder.is_dir():
            raise NotFoundError(f"CLIP weights folder not found: {folder}", hint=CLIP_HINT)
        if not (folder / "open_clip_config.json").is_file():
            raise NotFoundError(f"{folder} has no open_clip_config.json", hint="a local-dir: folder needs "
                                "open_clip_config.json next to its weights; or pass the weights file itself")
        return f"local-dir:{folder}", None, "local-dir"
    path = Path(text).expanduser()
    looks_like_path = isinstance(pretrained, os.PathLike) or path.suffix in CHECKPOINT_SUFFIXES or os.sep in text
    if looks_like_path:
        if not path.is_file():
            raise NotFoundError(f"CLIP checkpoint not found: {path}", hint=CLIP_HINT)
        if path.suffix not in CHECKPOINT_SUFFIXES:
            raise InvalidInputError(f"{path} is not a checkpoint file ({', '.join(CHECKPOINT_SUFFIXES)})", hint=CLIP_HINT)
        return model_name, str(path), "file"
    return model_name, text, "hub"


class ClipScorer:
    """Scorer protocol over an open_clip model (Eq. 2 with the paper's CLIP)."""

    name = "clip"

    def __init__(self, model_name: str = "ViT-B-32", pretrained=None, *, device: str = "cpu",
                 tau_s: float = CLIP_DEFAULT_TAU_S, batch_size: int = 32, margin: float = 0.1):
        name, arg, kind = resolve_pretrained(model_name, pretrained)
        open_clip = import_open_clip(offline=kind != "hub")
        try:
            model, _, preprocess = open_clip.create_model_and_transforms(name, pretrained=arg, device=device)
        except RuntimeError as e:
            if kind == "hub":
                raise NotFoundError(f"could not get CLIP weights {arg!r} for {name} from the hub: {e}".split("\n")[0],
                                    hint="on a machine without internet pass a local checkpoint; " + CLIP_HINT) from e
            raise InvalidInputError(f"{pretrained} does not fit open_clip model {name}: {e}".split("\n")[0],
                                    hint="check the model name matches the checkpoint (e.g. ViT-B-32 vs ViT-B-16)") from e
        except (FileNotFoundError, ValueError) as e:
            raise NotFoundError(f"open_clip could not build {name!r} with pretrained={arg!r}: {e}".split("\n")[0],
                                hint=CLIP_HINT) from e
        self.model = model.eval()
        self.model_name, self.pretrained, self.weights_kind = name, arg, kind
        self.device = device
        self.tokenizer = open_clip.get_tokenizer(name)
        size = model.visual.image_size
        self.image_size = int(size[0] if isinstance(size, (tuple, list)) else size)
        cfg = getattr(model.visual, "preprocess_cfg", None) or {}
        self.mean = np.asarray(cfg.get("mean", (0.48145466, 0.4578275, 0.40821073)), np.float32)
        self.std = np.asarray(cfg.get("std", (0.26862954, 0.26130258, 0.27577711)), np.float32)
        fill = tuple(int(round(255 * m)) for m in self.mean)
        self.crop = CropSpec(size=self.image_size, margin=margin, min_side=16, background="grey", fill=fill)
        self.default_tau_s = float(tau_s)
        self.batch_size = batch_size
        self.embed_dim = int(self.encode_text(["a"]).shape[1])

    def encode_text(self, phrases: Sequence[str]) -> np.ndarray:
        import torch

        tokens = self.tokenizer(check_phrases(phrases)).to(self.device)
        with torch.inference_mode():
            emb = self.model.encode_text(tokens, normalize=True)
        return emb.float().cpu().numpy()

    def preprocess(self, image: np.ndarray, masks: np.ndarray) -> np.ndarray:
        """(M, 3, S, S) float32: masked crops normalised for the image tower."""
        crops, _ = masked_crops(image, masks, self.crop)
        x = (crops.astype(np.float32) / 255.0 - self.mean) / self.std
        return np.ascontiguousarray(x.transpose(0, 3, 1, 2))

    def encode_masks(self, image: np.ndarray, masks: np.ndarray) -> np.ndarray:
        import torch

        image, masks = check_image_masks(image, masks)
        out = []
        with torch.inference_mode():
            for i in range(0, len(masks), self.batch_size):
                x = torch.from_numpy(self.preprocess(image, masks[i:i + self.batch_size])).to(self.device)
                out.append(self.model.encode_image(x, normalize=True).float().cpu().numpy())
        return np.concatenate(out)

    def score(self, text_emb: np.ndarray, image_emb: np.ndarray) -> np.ndarray:
        return cosine_scores(text_emb, image_emb)
