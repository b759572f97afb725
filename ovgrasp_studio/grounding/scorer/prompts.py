"""Prompt templates: the phrasings the offline scorer is trained on, and the ones inference encodes.

A *class* is (category, part) or (category, None) for the whole object. Its phrasings are
templates × the vocabulary's object aliases × part aliases (grounding/vocabulary.py), e.g.
"the handle of a mug", "a cup's grip", "mug handle", "grasp the coffee mug by its loop", and
for the whole object "a mug", "the whole cup", "pick up the tea mug". A few templates are
held out of training (``split="val"``) to measure how well the text side generalises to
unseen phrasings. The held-out synonyms of objects/splits.py (``HELDOUT_SYNONYMS``) are in
neither the vocabulary nor any training phrasing: ``split="heldout"`` phrases a class with
them (a test-time suite: the parser passes them through and the scorer reads them raw).
Only the seen categories have classes (objects/splits.py): the held-out ones are never trained.

At inference the target phrase is encoded as an *ensemble* (CLIP's prompt ensembling): the
mean of the normalised embeddings of ``INFERENCE_PART_TEMPLATES`` (or ``..._WHOLE_...``) with
the canonical names, re-normalised; ``part_prompt(target)`` ("the handle of a mug") is its
first member. Free text that names no known class is encoded as typed.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.vocabulary import VOCABULARY
from ovgrasp_studio.objects.splits import HELDOUT_SYNONYMS

PART_TEMPLATES = (
    "the {part} of a {obj}", "the {part} of the {obj}", "a {obj}'s {part}", "the {obj}'s {part}",
    "{obj} {part}", "the {obj} {part}", "{part} of {obj}", "a photo of the {part} of a {obj}",
    "grasp the {obj} by its {part}", "pick up the {obj} by the {part}", "the {part} part of a {obj}",
)
WHOLE_TEMPLATES = (
    "a {obj}", "the {obj}", "the whole {obj}", "the entire {obj}", "a photo of a {obj}",
    "pick up the {obj}", "grasp the {obj}", "the complete {obj}",
)
VAL_PART_TEMPLATES = ("the {part} on a {obj}", "hold the {obj} by the {part}")
VAL_WHOLE_TEMPLATES = ("all of the {obj}", "a {obj} on a table")

INFERENCE_PART_TEMPLATES = ("the {part} of a {obj}", "a {obj}'s {part}", "{obj} {part}",
                            "a photo of the {part} of a {obj}")
INFERENCE_WHOLE_TEMPLATES = ("a {obj}", "the whole {obj}", "a photo of a {obj}", "the entire {obj}")


def classes() -> list[tuple[str, str | None]]:
    """Every (category, part) of the library's seen categories, then (category, None) per category:
    the offline scorer's training classes (held-out categories have none)."""
    from ovgrasp_studio.objects.library import categories
    from ovgrasp_studio.objects.splits import HELDOUT_CATEGORIES

    cats = {c: parts for c, parts in categories().items() if c not in HELDOUT_CATEGORIES}
    return [(c, p) for c, parts in cats.items() for p in parts] + [(c, None) for c in cats]


def _article(text: str) -> str:
    """'a X' → 'an X' before a vowel sound (by spelling)."""
    words = text.split(" ")
    for i in range(len(words) - 1):
        if words[i] in ("a", "A") and words[i + 1][:1].lower() in "aeiou":
            words[i] = "an" if words[i] == "a" else "An"
    return " ".join(words)


def _fill(template: str, obj: str, part: str | None = None) -> str:
    return _article(template.format(obj=obj, part=part or ""))


def _object_words(category: str) -> list[str]:
    entry = VOCABULARY.get(category)
    if entry is None:
        return [category]
    words = [entry["display"]] + [a for a in entry["aliases"] if not a.endswith("-shaped") and a != category]
    if category not in ("tshape",):
        words.append(category)
    return list(dict.fromkeys(w.replace("t-", "T-") if w.startswith("t-") else w for w in words))


def _part_words(category: str, part: str) -> list[str]:
    entry = VOCABULARY.get(category)
    if entry is None or part not in entry["parts"]:
        return [part]
    display, aliases = entry["parts"][part]
    return list(dict.fromkeys([display, *aliases, part]))


def canonical_names(category: str, part: str | None) -> tuple[str, str | None]:
    entry = VOCABULARY.get(category)
    obj = entry["display"] if entry else category
    if part is None:
        return obj, None
    return obj, (entry["parts"][part][0] if entry and part in entry["parts"] else part)


PHRASING_SPLITS = ("train", "val", "heldout")


def phrasings(category: str, part: str | None, split: str = "train") -> list[str]:
    """All phrasings of a class for ``split`` = "train" (training templates and words), "val"
    (held-out templates, training words) or "heldout" (every template with at least one held-out
    synonym: the object's or the part's; empty when the class has none)."""
    if split not in PHRASING_SPLITS:
        raise InvalidInputError(f"unknown phrasing split {split!r}", hint=f"use one of {', '.join(PHRASING_SPLITS)}")
    if split == "heldout":
        return _heldout_phrasings(category, part)
    objs = _object_words(category)
    if part is None:
        templates = WHOLE_TEMPLATES if split == "train" else VAL_WHOLE_TEMPLATES
        return list(dict.fromkeys(_fill(t, o) for t in templates for o in objs))
    templates = PART_TEMPLATES if split == "train" else VAL_PART_TEMPLATES
    parts = _part_words(category, part)
    return list(dict.fromkeys(_fill(t, o, p) for t in templates for o in objs for p in parts))


def _heldout_phrasings(category: str, part: str | None) -> list[str]:
    held = HELDOUT_SYNONYMS.get(category, {})
    objs, held_objs = _object_words(category), list(held.get(None, ()))
    if part is None:
        return list(dict.fromkeys(_fill(t, o) for t in WHOLE_TEMPLATES + VAL_WHOLE_TEMPLATES for o in held_objs))
    parts, held_parts = _part_words(category, part), list(held.get(part, ()))
    pairs = [(o, p) for o in held_objs for p in parts + held_parts] + [(o, p) for o in objs for p in held_parts]
    return list(dict.fromkeys(_fill(t, o, p) for t in PART_TEMPLATES + VAL_PART_TEMPLATES for o, p in pairs))


def inference_phrases(category: str, part: str | None) -> list[str]:
    """The ensemble for a class with its canonical names; the first is grounding's part_prompt."""
    obj, part_name = canonical_names(category, part)
    templates = INFERENCE_WHOLE_TEMPLATES if part is None else INFERENCE_PART_TEMPLATES
    return [_fill(t, obj, part_name) for t in templates]


def target_phrases(target) -> list[str]:
    """Phrases for a grounding.instruction.TargetPhrase (or anything with .object and .part)."""
    return inference_phrases(target.object, target.part)


def encode_ensemble(scorer, phrases: Sequence[str]) -> np.ndarray:
    """(D,) the normalised mean of the phrases' normalised embeddings."""
    emb = scorer.encode_text(list(phrases)).mean(axis=0)
    return (emb / max(float(np.linalg.norm(emb)), 1e-12)).astype(np.float32)


def encode_target(scorer, target) -> np.ndarray:
    """(D,) text embedding of a TargetPhrase, or of a free-text string as typed."""
    if isinstance(target, str):
        return scorer.encode_text([target])[0]
    return encode_ensemble(scorer, target_phrases(target))
