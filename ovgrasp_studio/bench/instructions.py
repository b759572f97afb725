"""Benchmark v2's instructions: every labelled part of every category, in many phrasings.

A trial's instruction is drawn (deterministically, from the trial's seed) from templates ×
the vocabulary's object synonyms × part synonyms (grounding/vocabulary.py). The templates are
split: ``DEV_TEMPLATES`` may be seen while choosing anything (validation runs), ``TEST_TEMPLATES``
appear only in test runs, together with the held-out synonyms of objects/splits.py (words the
project never saw). Whole-object requests ("pick up the kettle") are asked too: their target is
the object, so any held grasp is aligned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

DEV_TEMPLATES = ("grasp the {o} by its {p}", "pick up the {o} by the {p}", "grab the {o}'s {p}",
                 "lift the {o} using its {p}", "hold the {p} of the {o}", "take the {o} at the {p}")
TEST_TEMPLATES = ("could you pick the {o} up by the {p}?", "seize the {o} near its {p}",
                  "get hold of the {o} with the {p}", "the {o}, by the {p} please")
DEV_WHOLE = ("pick up the {o}", "grasp the {o}")
TEST_WHOLE = ("please hand me the {o}",)
PHRASING_SETS = ("dev", "test")


@dataclass(frozen=True)
class Ask:
    """One instruction with what it asks for (the judge's target; the method sees the text only)."""
    text: str
    category: str
    part: str | None            # None: the whole object
    template: str
    heldout_words: bool         # uses a held-out synonym (test phrasings only)

    def to_dict(self) -> dict:
        return {"text": self.text, "category": self.category, "part": self.part, "template": self.template,
                "heldout_words": self.heldout_words}


def _words(category: str, part: str | None, phrasing: str) -> list[tuple[str, str | None, bool]]:
    """(object word, part word, held out?) pairs a phrasing set may use."""
    from ovgrasp_studio.grounding.vocabulary import VOCABULARY
    from ovgrasp_studio.objects.splits import HELDOUT_SYNONYMS

    # a category or part the vocabulary has no words for (a real or user mesh's): its own name
    entry = VOCABULARY.get(category) or {"display": category.replace("_", " "), "aliases": [], "parts": {}}
    objects = [a for a in dict.fromkeys([entry["display"], *entry["aliases"]]) if "'" not in a]
    words = entry["parts"].get(part) or (str(part).replace("_", " "), [])
    parts = [None] if part is None else list(dict.fromkeys([words[0], *words[1]]))
    pairs = [(o, p, False) for o in objects for p in parts]
    if phrasing == "test":
        held = HELDOUT_SYNONYMS.get(category, {})
        pairs += [(o, p, True) for o in held.get(None, ()) for p in parts]
        if part is not None:
            pairs += [(entry["display"], p, True) for p in held.get(part, ())]
    return pairs


def asks(category: str, part: str | None, phrasing: str = "dev", relation_word: str | None = None) -> list[Ask]:
    """Every instruction of ``phrasing`` ("dev" or "test") for (category, part), in a fixed order;
    ``relation_word`` ("leftmost", "biggest") goes before every object word."""
    if phrasing not in PHRASING_SETS:
        raise InvalidInputError(f"unknown phrasing set {phrasing!r}", hint=f"use one of {', '.join(PHRASING_SETS)}")
    if part is None:
        templates = DEV_WHOLE if phrasing == "dev" else TEST_WHOLE
    else:
        templates = DEV_TEMPLATES if phrasing == "dev" else TEST_TEMPLATES
    before = f"{relation_word} " if relation_word else ""
    return [Ask(t.format(o=before + o, p=p or ""), category, part, t, held)
            for o, p, held in _words(category, part, phrasing) for t in templates]


def draw(category: str, part: str | None, seed: int, phrasing: str = "dev", relation_word: str | None = None) -> Ask:
    """The instruction of one trial: a seeded draw, held-out words in a third of test draws."""
    pool = asks(category, part, phrasing, relation_word)
    rng = np.random.default_rng([seed, len(category), sum(map(ord, category + (part or "")))])
    held = [a for a in pool if a.heldout_words]
    if held and rng.random() < 1 / 3:
        return held[int(rng.integers(len(held)))]
    plain = [a for a in pool if not a.heldout_words]
    return plain[int(rng.integers(len(plain)))]
