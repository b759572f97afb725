"""The offline scorer: a small CLIP-style dual encoder the project trains itself (train.py).

Image tower: a 6-conv CNN (stride-2 stem, widths 32-64-128-192, ~0.8 M parameters) over
two concentric crops of each mask, stacked as 8 channels at 48 × 48 px:

- a *local* crop (mask box + 15 % margin, grey outside the mask) with the mask as channel 4;
- a *context* crop (3 × the mask box, capped at and shifted into the view, pixels kept)
  with the mask as channel 8,

so the tower sees the region's shape and what it is attached to (a T-shape's stem and bar
look alike until you see which end the crossbar is on). With ``geometry`` (the default of
weights trained since session 8) each crop also carries the view's normals and relative depth
(geometry.py): 14 channels, so parts of one colour are told apart by shape. Text tower: frozen
all-MiniLM-L6-v2 (text_encoder.py) plus a learned two-layer projection. Both end in L2-normalised 128-d
vectors; Eq. (2) is their dot product. Weights: safetensors (fp16) + a JSON config under
``assets/scorer/``.
"""

from __future__ import annotations

import json
import os
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.grounding.scorer.base import check_image_masks, check_phrases, cosine_scores
from ovgrasp_studio.grounding.scorer.crops import CropSpec, masked_crops
from ovgrasp_studio.paths import ASSETS_DIR

WEIGHTS_DIR = ASSETS_DIR / "scorer"
WEIGHTS_NAME = "dual_encoder.safetensors"
CONFIG_NAME = "dual_encoder.json"
TRAIN_HINT = "train it with `ovgrasp-studio train scorer` (or grounding.scorer.train.train_scorer), or use make_scorer('clip', pretrained=...)"


@dataclass(frozen=True)
class DualEncoderConfig:
    crop_size: int = 48
    local_margin: float = 0.15
    context_margin: float = 1.0          # context side = 3 × the mask box
    min_side: float = 12.0
    widths: tuple[int, ...] = (32, 64, 128, 192)
    extra_blocks: tuple[int, ...] = (1, 2)      # a second conv after these stages (0-based, after the stem)
    embed_dim: int = 128
    text_dim: int = 384                  # MiniLM
    text_hidden: int = 256
    tau_s: float = 0.5                   # default threshold on this scorer's cosine (calibrated by train.py)
    geometry: bool = False               # + normals and relative depth per crop (geometry.py); False: older weights
    meta: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["widths"], d["extra_blocks"] = list(self.widths), list(self.extra_blocks)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "DualEncoderConfig":
        known = {f for f in cls.__dataclass_fields__}
        d = {k: v for k, v in d.items() if k in known}
        for k in ("widths", "extra_blocks"):
            if k in d:
                d[k] = tuple(int(x) for x in d[k])
        return cls(**d)

    @property
    def local_spec(self) -> CropSpec:
        return CropSpec(size=self.crop_size, margin=self.local_margin, min_side=self.min_side, background="grey")

    @property
    def context_spec(self) -> CropSpec:
        return CropSpec(size=self.crop_size, margin=self.context_margin, min_side=3 * self.min_side, background="keep",
                        within_image=True)


def in_channels(config: DualEncoderConfig) -> int:
    return 14 if config.geometry else 8


def tower_input(image: np.ndarray, masks: np.ndarray, config: DualEncoderConfig,
                geometry: np.ndarray | None = None) -> np.ndarray:
    """(M, C, S, S) uint8: local RGB + mask, context RGB + mask (mask scaled to 0..255); with
    ``config.geometry`` then local and context crops of the (H,W,3) ``geometry`` image."""
    local, local_m = masked_crops(image, masks, config.local_spec)
    ctx, ctx_m = masked_crops(image, masks, config.context_spec)
    to8 = lambda m: np.rint(m * 255).astype(np.uint8)[..., None]  # noqa: E731
    parts = [local, to8(local_m), ctx, to8(ctx_m)]
    if config.geometry:
        if geometry is None:
            raise InvalidInputError("this offline scorer reads shape (normals and depth) beside colour, "
                                    "and was given a bare image", hint="pass the View itself, not View.rgb")
        parts += [masked_crops(geometry, masks, config.local_spec)[0], masked_crops(geometry, masks, config.context_spec)[0]]
    x = np.concatenate(parts, axis=-1)
    return np.ascontiguousarray(x.transpose(0, 3, 1, 2))


def build_model(config: DualEncoderConfig):
    """The torch module (image tower, text projection, logit scale)."""
    import torch
    from torch import nn

    def block(cin: int, cout: int, stride: int = 1) -> nn.Module:
        return nn.Sequential(nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False), nn.BatchNorm2d(cout),
                             nn.ReLU(inplace=True))

    class ImageTower(nn.Module):
        def __init__(self):
            super().__init__()
            w = config.widths
            layers = [block(in_channels(config), w[0], 2)]
            for k, (cin, cout) in enumerate(zip(w[:-1], w[1:])):
                layers.append(block(cin, cout, 2))
                if k in config.extra_blocks:
                    layers.append(block(cout, cout))
            self.features = nn.Sequential(*layers)
            self.head = nn.Sequential(nn.Linear(2 * w[-1], w[-1]), nn.ReLU(inplace=True), nn.Linear(w[-1], config.embed_dim))

        def forward(self, x_uint8: torch.Tensor) -> torch.Tensor:
            x = x_uint8.float() / 255.0 - 0.5
            f = self.features(x)
            f = torch.cat([f.mean(dim=(2, 3)), f.amax(dim=(2, 3))], dim=1)     # average + max pooling
            return nn.functional.normalize(self.head(f), dim=-1)

    class TextProjection(nn.Module):
        def __init__(self):
            super().__init__()
            self.net = nn.Sequential(nn.Linear(config.text_dim, config.text_hidden), nn.GELU(),
                                     nn.Linear(config.text_hidden, config.embed_dim))
            self.skip = nn.Linear(config.text_dim, config.embed_dim, bias=False)

        def forward(self, minilm: torch.Tensor) -> torch.Tensor:
            return nn.functional.normalize(self.net(minilm) + self.skip(minilm), dim=-1)

    class DualEncoder(nn.Module):
        def __init__(self):
            super().__init__()
            self.image = ImageTower()
            self.text = TextProjection()
            self.logit_scale = nn.Parameter(torch.tensor(float(np.log(10.0))))   # learnable temperature

    return DualEncoder()


def save_dual_encoder(model, config: DualEncoderConfig, directory: str | os.PathLike = WEIGHTS_DIR) -> tuple[Path, Path]:
    """Weights as fp16 safetensors + config JSON (atomic writes); returns both paths."""
    from safetensors.torch import save as st_save

    from ovgrasp_studio.atomic import write_bytes, write_json

    directory = Path(directory)
    state = {k: v.detach().to("cpu").half().contiguous() if v.is_floating_point() else v.detach().to("cpu").contiguous()
             for k, v in model.state_dict().items()}
    weights, cfg = directory / WEIGHTS_NAME, directory / CONFIG_NAME
    write_bytes(weights, st_save(state, metadata={"format": "pt", "model": "ovgrasp dual encoder"}))
    write_json(cfg, config.to_dict())
    return weights, cfg


def read_config(directory: str | os.PathLike | None = None) -> DualEncoderConfig:
    """The scorer's config alone (its calibrated tau_s, crop sizes): no torch, no weights."""
    directory = Path(directory) if directory is not None else WEIGHTS_DIR
    cfg = directory / CONFIG_NAME
    if not cfg.is_file():
        raise NotFoundError(f"offline scorer file not found: {cfg}", hint=TRAIN_HINT)
    try:
        return DualEncoderConfig.from_dict(json.loads(cfg.read_text()))
    except (ValueError, OSError, TypeError, AttributeError) as e:
        raise InvalidInputError(f"could not read the offline scorer config {cfg}: {e}".split("\n")[0],
                                hint=f"delete the folder's files and {TRAIN_HINT}") from e


def load_dual_encoder(directory: str | os.PathLike | None = None):
    """(model in eval mode, config) from a folder holding dual_encoder.safetensors + .json."""
    from safetensors.torch import load_file

    directory = Path(directory) if directory is not None else WEIGHTS_DIR
    weights, cfg = directory / WEIGHTS_NAME, directory / CONFIG_NAME
    for path in (weights, cfg):
        if not path.is_file():
            raise NotFoundError(f"offline scorer file not found: {path}", hint=TRAIN_HINT)
    try:
        config = DualEncoderConfig.from_dict(json.loads(cfg.read_text()))
        state = load_file(str(weights))
    except (ValueError, OSError, TypeError) as e:
        raise InvalidInputError(f"could not read the offline scorer in {directory}: {e}".split("\n")[0],
                                hint=f"delete the folder's files and {TRAIN_HINT}") from e
    model = build_model(config)
    own = model.state_dict()
    if set(own) != set(state) or any(tuple(own[k].shape) != tuple(state[k].shape) for k in own):
        raise InvalidInputError(f"{weights} does not match its config {cfg}",
                                hint=f"the two files come from different runs; {TRAIN_HINT}")
    model.load_state_dict({k: v.to(own[k].dtype) for k, v in state.items()})
    return model.eval(), config


@contextmanager
def torch_threads(n: int | None):
    """Run torch ops with ``n`` intra-op threads (None: leave as is), restoring the setting after.

    The tower's batches are small: on a busy 2-core machine one thread measured 5-10× faster
    than two (OpenMP threads wait for each other when the cores are shared).
    """
    import torch

    if n is None:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


class DualEncoderScorer:
    """The Scorer protocol over a trained DualEncoder."""

    name = "offline"

    def __init__(self, model, config: DualEncoderConfig, text_encoder=None, batch_size: int = 256,
                 threads: int | None = 1):
        self.model = model.eval()
        self.config = config
        self.embed_dim = config.embed_dim
        self.default_tau_s = float(config.tau_s)
        self.batch_size = batch_size
        self.threads = threads
        self._text_encoder = text_encoder
        self._text_cache: dict[str, np.ndarray] = {}

    @classmethod
    def load(cls, directory: str | os.PathLike | None = None, **kwargs) -> "DualEncoderScorer":
        model, config = load_dual_encoder(directory)
        return cls(model, config, **kwargs)

    @property
    def text_encoder(self):
        if self._text_encoder is None:
            from ovgrasp_studio.grounding.scorer.text_encoder import shared_minilm
            self._text_encoder = shared_minilm()
        return self._text_encoder

    def encode_text(self, phrases: Sequence[str]) -> np.ndarray:
        import torch

        phrases = check_phrases(phrases)
        missing = list(dict.fromkeys(p for p in phrases if p not in self._text_cache))
        if missing:
            with torch.inference_mode(), torch_threads(self.threads):
                emb = self.model.text(torch.from_numpy(self.text_encoder.embed(missing))).numpy()
            self._text_cache.update(zip(missing, emb.astype(np.float32)))
        return np.stack([self._text_cache[p] for p in phrases])

    def encode_masks(self, image, masks: np.ndarray) -> np.ndarray:
        """``image``: a View (colour and depth) or, for weights without geometry, its (H,W,3) rgb."""
        rgb, masks = check_image_masks(image, masks)
        geometry = None
        if self.config.geometry and hasattr(image, "depth"):
            from ovgrasp_studio.grounding.scorer.geometry import geometry_image
            geometry = geometry_image(image)
        return self.encode_inputs(tower_input(rgb, masks, self.config, geometry))

    def encode_inputs(self, x: np.ndarray) -> np.ndarray:
        """(M, D) from precomputed tower inputs (M, C, S, S) uint8."""
        import torch

        out = []
        with torch.inference_mode(), torch_threads(self.threads):
            for i in range(0, len(x), self.batch_size):
                out.append(self.model.image(torch.from_numpy(np.ascontiguousarray(x[i:i + self.batch_size]))).numpy())
        return np.concatenate(out).astype(np.float32) if out else np.zeros((0, self.embed_dim), np.float32)

    def score(self, text_emb: np.ndarray, image_emb: np.ndarray) -> np.ndarray:
        return cosine_scores(text_emb, image_emb)
