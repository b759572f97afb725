"""Does the offline scorer know what it is asked? The target phrase against the concepts it was
trained on (every part and whole of its seen categories), in the scorer's own text space.

An open parser passes unknown words through ("the spout of a kettle"); the offline scorer then
maps them to whatever trained concept is nearest, and a run could report a semantic success it
cannot have. The run says so instead: ``familiar`` is False when the nearest trained concept is
less similar than ``FAMILIAR_SIMILARITY``, and the nearest concepts are listed with their
similarity (CLI, --json ``grounding.status``, the recording's summary).

The threshold is chosen on held-out phrasings (the scorer's "val" templates) of the trained
concepts: the largest value (in steps of 0.01) that flags at most 5 % of them. For the session-8
scorer (24 seen categories, shape channels) that is 0.67; how often it then fires on the held-out
categories' and held-out synonyms' phrases is measured, not chosen on
(benchmarks/bench_open_vocab.py --familiarity, open_vocab.json ``familiarity``). Some unseen
phrases sit close to a trained concept and may transfer ("the spout of a kettle" next to "the
spout of a teapot"). CLIP-style scorers with real weights know no fixed concept list: for them
nothing is claimed.
"""

from __future__ import annotations

import numpy as np

FAMILIAR_SIMILARITY = 0.67
# weights trained before session 8 carry no category list: they knew the 10 original categories
LEGACY_CATEGORIES = ("bottle", "bowl", "box", "mug", "hammer", "scissors", "tshape", "pan", "spatula", "knife")


def trained_concepts(scorer=None) -> list[str]:
    """The offline scorer's training concepts, each by its canonical inference phrase: the
    categories its config says it was trained on (weights without that record: LEGACY_CATEGORIES)."""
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
