"""The zero-shot protocol holds: no training or calibration path reads a held-out category or
a held-out synonym (objects/splits.py)."""

from __future__ import annotations

import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.scorer.prompts import PHRASING_SPLITS, classes, inference_phrases, phrasings
from ovgrasp_studio.grounding.vocabulary import VOCABULARY
from ovgrasp_studio.objects.library import categories
from ovgrasp_studio.objects.splits import HELDOUT_CATEGORIES, HELDOUT_SYNONYMS, seen_categories, split_of


def _heldout_words() -> set[str]:
    """One-word names of the held-out categories, less the words a seen category's own names use
    ("brush" names a paintbrush and is half of a seen "tooth brush")."""
    words = set()
    for c in HELDOUT_CATEGORIES:
        entry = VOCABULARY.get(c, {})
        words |= {c.replace("_", " "), *(a for a in entry.get("aliases", ()) if " " not in a)}
    seen = {w for c, e in VOCABULARY.items() if c not in HELDOUT_CATEGORIES for a in [e["display"], *e["aliases"]]
            for w in a.split()}
    return words - seen


def _synonyms() -> set[str]:
    return {w for per_part in HELDOUT_SYNONYMS.values() for words in per_part.values() for w in words}


def test_splits_are_the_protocols():
    assert [split_of(i) for i in (0, 19, 20, 39, 40, 59)] == ["train", "train", "val", "val", "test", "test"]
    assert len(HELDOUT_CATEGORIES) >= 8 and len(set(HELDOUT_CATEGORIES)) == len(HELDOUT_CATEGORIES)
    with pytest.raises(ValueError):
        split_of(60)


def test_the_library_has_the_heldout_categories_and_training_never_sees_them():
    cats = categories()
    missing = [c for c in HELDOUT_CATEGORIES if c not in cats]
    assert not missing, f"held-out categories not in the library: {missing}"
    trained = {c for c, _ in classes()}
    assert trained == set(seen_categories(cats)) and not trained & set(HELDOUT_CATEGORIES)


def test_no_training_phrasing_names_a_heldout_category_or_synonym():
    banned = _heldout_words()
    synonyms = _synonyms()
    for cat, part in classes():
        for split in ("train", "val"):
            for phrase in phrasings(cat, part, split):
                words = set(phrase.lower().replace("'s", "").split())
                assert not words & banned, (phrase, words & banned)
                assert not any(s in phrase.lower() for s in synonyms if " " in s or s in words), phrase


def test_heldout_synonyms_are_unknown_to_the_vocabulary_and_phrased_at_test_only():
    known = {a for e in VOCABULARY.values() for a in [e["display"], *e["aliases"]]}
    known |= {a for e in VOCABULARY.values() for display, aliases in e["parts"].values() for a in [display, *aliases]}
    assert not _synonyms() & known
    assert "heldout" in PHRASING_SPLITS
    assert any("loop" in p for p in phrasings("mug", "handle", "heldout"))
    assert phrasings("mug", "body", "heldout") and all("teacup" in p for p in phrasings("mug", "body", "heldout"))
    for cat, per_part in HELDOUT_SYNONYMS.items():
        assert cat not in HELDOUT_CATEGORIES and cat in categories(), cat
        assert set(per_part) - {None} <= set(categories()[cat]), cat


def test_the_scorer_training_data_refuses_heldout_categories_before_building_them(monkeypatch):
    from ovgrasp_studio.grounding.scorer import data
    from ovgrasp_studio.objects import library

    built = []
    monkeypatch.setattr(library, "_load", lambda name: built.append(name))
    names = data.train_instances()
    assert names and not {n.split("/")[0] for n in names} & set(HELDOUT_CATEGORIES)
    assert {int(n.split("/")[1]) for n in names} == set(range(20))             # the train split only
    with pytest.raises(InvalidInputError, match="held-out"):
        data.train_instances(["mug", HELDOUT_CATEGORIES[0]])
    spec = data.CropDatasetSpec(instances=(f"{HELDOUT_CATEGORIES[0]}/000",))
    with pytest.raises(InvalidInputError, match="held-out"):
        data.observation_crops(spec.instances[0], 0, spec, data.DualEncoderConfig(geometry=True))
    assert built == []
    assert HELDOUT_CATEGORIES[0] not in data.seen_training_categories()


def test_grasp_labels_for_training_are_never_made_or_read_for_heldout_categories(tmp_path):
    import json

    from ovgrasp_studio.datagen.generate import select_instances
    from ovgrasp_studio.datagen.reader import GraspViewDataset

    held = HELDOUT_CATEGORIES[0]
    with pytest.raises(InvalidInputError, match="held-out"):
        select_instances([held], 1, 0)
    assert select_instances([held], 0, 1) == [("test", f"{held}/040")]   # test labels (chance rates) are allowed
    (tmp_path / "manifest.json").write_text(json.dumps({"dataset_version": "grasps-v1",
                                                        "instances": [{"name": f"{held}/000", "split": "train"}]}))
    with pytest.raises(InvalidInputError, match="held-out"):
        GraspViewDataset(tmp_path, "train")


def test_familiarity_knows_only_what_the_scorer_trained_on():
    from types import SimpleNamespace

    from ovgrasp_studio.grounding.familiarity import LEGACY_CATEGORIES, trained_concepts

    legacy = trained_concepts(SimpleNamespace(config=SimpleNamespace(meta={})))
    assert legacy and all(any(f" {c}" in p or p.endswith(c) for c in ("bottle", "bowl", "box", "mug", "hammer", "scissors",
                                                                       "T-shaped part", "frying pan", "spatula", "knife"))
                          for p in legacy)
    assert len(LEGACY_CATEGORIES) == 10
    new = trained_concepts(SimpleNamespace(config=SimpleNamespace(meta={"categories": ["mug"]})))
    assert new == [inference_phrases("mug", p)[0] for p in categories()["mug"]] + [inference_phrases("mug", None)[0]]
