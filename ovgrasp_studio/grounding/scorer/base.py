"""The interface every vision-language scorer offers: Eq. (2) of the paper.

s_{v,k} = cos(E_text(L), E_image(m_{v,k})): a scorer embeds the target phrase and each masked
region of a view into one space, both L2-normalised, so the score is a dot product. Two
backends implement it (``make_scorer``): open_clip CLIP (the paper's) and the offline dual
encoder the project trains itself. Scores are raw cosines in [-1, 1]; each backend states the
tau_s that suits its own cosine range (``default_tau_s``, see docs/scorer.md).
"""

from __future__ import annotations

from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from ovgrasp_studio.errors import InvalidInputError


@runtime_checkable
class Scorer(Protocol):
    name: str
    embed_dim: int
    default_tau_s: float          # tau_s on this scorer's raw cosine (Eq. 4)

    def encode_text(self, phrases: Sequence[str]) -> np.ndarray:
        """(P, D) float32, rows L2-normalised."""

    def encode_masks(self, image, masks: np.ndarray) -> np.ndarray:
        """(M, D) float32 embeddings of the masked crops of a view, rows L2-normalised. ``image``:
        a grounding.views.View (scorers that read shape use its depth) or an (H,W,3) uint8 image."""

    def score(self, text_emb: np.ndarray, image_emb: np.ndarray) -> np.ndarray:
        """Cosine similarity: (P, M) for (P, D) text, (M,) for one (D,) text embedding."""


def cosine_scores(text_emb: np.ndarray, image_emb: np.ndarray) -> np.ndarray:
    """Eq. (2) for already-normalised embeddings; re-normalises defensively (a cosine must be one)."""
    t = np.asarray(text_emb, dtype=np.float32)
    im = np.asarray(image_emb, dtype=np.float32)
    single = t.ndim == 1
    t2 = t[None] if single else t
    if t2.ndim != 2 or im.ndim != 2 or t2.shape[1] != im.shape[1]:
        raise InvalidInputError(f"text embeddings {t.shape} and image embeddings {im.shape} do not match",
                                hint="encode both with the same scorer: (P, D) text and (M, D) masks")
    t2 = t2 / np.maximum(np.linalg.norm(t2, axis=1, keepdims=True), 1e-12)
    im = im / np.maximum(np.linalg.norm(im, axis=1, keepdims=True), 1e-12)
    s = t2 @ im.T
    return s[0] if single else s


def check_phrases(phrases) -> list[str]:
    if isinstance(phrases, str):
        phrases = [phrases]
    phrases = list(phrases)
    if not phrases or not all(isinstance(p, str) and p.strip() for p in phrases):
        raise InvalidInputError("phrases must be a non-empty list of non-empty strings",
                                hint="e.g. ['the handle of a mug']; see grounding.instruction.part_prompt")
    return [p.strip() for p in phrases]


def check_image_masks(image, masks) -> tuple[np.ndarray, np.ndarray]:
    """(H,W,3) uint8 image (a View's rgb) and (M,H,W) bool masks of the same size; a (H,W) mask means M = 1."""
    image = np.asarray(getattr(image, "rgb", image))
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InvalidInputError(f"the view image must be (H,W,3) uint8, got {image.shape} {image.dtype}",
                                hint="pass View.rgb")
    masks = np.asarray(masks)
    if masks.ndim == 2:
        masks = masks[None]
    if masks.ndim != 3 or masks.shape[1:] != image.shape[:2]:
        raise InvalidInputError(f"masks must be (M,H,W) with H,W = {image.shape[:2]}, got {masks.shape}",
                                hint="one boolean mask per region, the size of the view")
    if masks.dtype != bool:
        if not np.isin(np.unique(masks), (0, 1)).all():
            raise InvalidInputError("masks must be boolean (or 0/1)", hint="threshold soft masks first")
        masks = masks.astype(bool)
    empty = np.flatnonzero(~masks.reshape(len(masks), -1).any(axis=1))
    if len(empty):
        raise InvalidInputError(f"mask {int(empty[0])} is empty ({len(empty)} of {len(masks)} masks have no pixel)",
                                hint="drop empty masks before scoring; an empty region has no crop")
    return image, masks


def score_views(scorer: Scorer, target, views: Sequence, view_masks: Sequence) -> list[np.ndarray]:
    """s_{v,k} of one target over every view: a list of (M_v,) float32 arrays (empty for a view without masks).

    ``target``: a (D,) text embedding, a phrase (encoded as typed) or a TargetPhrase (its prompt
    ensemble, prompts.encode_target). ``view_masks`` holds per view an (M,H,W) bool array or
    an object with a ``.masks`` attribute (grounding.sam.ViewMasks).
    """
    if isinstance(target, np.ndarray):
        text = np.asarray(target, np.float32).reshape(-1)
    else:
        from ovgrasp_studio.grounding.scorer.prompts import encode_target
        text = encode_target(scorer, target)
    out = []
    for view, vm in zip(views, view_masks, strict=True):
        masks = np.asarray(getattr(vm, "masks", vm))
        out.append(np.zeros(0, np.float32) if len(masks) == 0
                   else scorer.score(text, scorer.encode_masks(view, masks)).astype(np.float32))
    return out
