"""Does the offline scorer know what it is asked? The target phrase against the concepts it was
trained on (every part and whole of its seen categories), in the scorer's own text space.

An open parser passes unknown words through ("the spout of a kettle"); the offline scorer then
maps them to whatever trained concept is nearest, and a run could report a semantic success it
cannot have. The run says so instead: ``familiar`` is False when the nearest trained concept is
less similar than ``FAMILIAR_SIMILARITY``, and the nearest concepts are listed with their
similarity (CLI, --json ``grounding.status``, the recording's summary).

The threshold was chosen on held-out phrasings (the scorer's "val" templates) of the trained
concepts: at 0.70, 4 % of them (8 of 192) fall below it, against 55 % of phrases naming 20
parts of objects the library does not have (benchmarks/results/open_vocab.json, familiarity).
Some unseen phrases sit close to a trained concept and may transfer ("the heavy end of a
hammer" is 0.87 from "the head of a hammer"). CLIP-style scorers with real weights know no
fixed concept list: for them nothing is claimed.
"""

from __future__ import annotations

import numpy as np

FAMILIAR_SIMILARITY = 0.70
# weights trained before session 8 carry no category list: they knew the 10 original categories
LEGACY_CATEGORIES = ("bottle", "bowl", "box", "mug", "hammer", "scissors", "tshape", "pan", "spatula", "knife")


def trained_concepts(scorer=None) -> list[str]:
    """The offline scorer's training concepts, each by its canonical inference phrase: the
    categories its config says it was trained on (older weights: the seen categories)."""
    from ovgrasp_studio.grounding.scorer.prompts import classes, inference_phrases

    trained = getattr(getattr(scorer, "config", None), "meta", {}).get("categories") or LEGACY_CATEGORIES
    return [inference_phrases(c, p)[0] for c, p in classes() if c in trained]


def nearest_concepts(scorer, phrase: str, k: int = 3) -> list[dict]:
    concepts = trained_concepts(scorer)
    emb = np.asarray(scorer.encode_text([phrase, *concepts]), np.float64)
    emb /= np.linalg.norm(emb, axis=1, keepdims=True)
    sims = emb[1:] @ emb[0]
    order = np.argsort(-sims)[:k]
    return [{"concept": concepts[i], "similarity": round(float(sims[i]), 3)} for i in order]


def familiarity(scorer, phrase: str) -> dict | None:
    """{"familiar", "similarity", "nearest", "threshold"} for the offline scorer; None for others."""
    if getattr(scorer, "name", None) != "offline":
        return None
    nearest = nearest_concepts(scorer, phrase)
    best = nearest[0]["similarity"]
    return {"familiar": bool(best >= FAMILIAR_SIMILARITY), "similarity": best, "nearest": nearest,
            "threshold": FAMILIAR_SIMILARITY}
