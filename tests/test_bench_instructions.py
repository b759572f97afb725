"""Benchmark v2's instruction bank: every part asked, dev and test phrasings apart, parsed right."""

import pytest

from ovgrasp_studio.bench.instructions import DEV_TEMPLATES, TEST_TEMPLATES, asks, draw
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.instruction import RuleBasedParser
from ovgrasp_studio.objects.library import categories
from ovgrasp_studio.objects.splits import HELDOUT_SYNONYMS


def test_dev_and_test_phrasings_share_no_template_and_dev_has_no_heldout_word():
    assert not set(DEV_TEMPLATES) & set(TEST_TEMPLATES)
    held = {w for per in HELDOUT_SYNONYMS.values() for words in per.values() for w in words}   # in no category's dev asks
    for category, parts in categories().items():
        for part in (None, *parts):
            dev = asks(category, part, "dev")
            assert dev and not any(a.heldout_words for a in dev)
            assert not any(w in a.text.split() for a in dev for w in held if " " not in w)
            test = asks(category, part, "test")
            assert test and {a.template for a in test}.isdisjoint({a.template for a in dev})


@pytest.mark.parametrize("category", ["mug", "bottle", "knife", "pan"])
def test_every_ask_parses_to_what_it_asks(category):
    parser = RuleBasedParser()
    for part in (None, *categories()[category]):
        for phrasing in ("dev", "test"):
            for a in asks(category, part, phrasing):
                t = parser.parse(a.text)
                if a.heldout_words:                    # unknown words pass through verbatim
                    assert t.part is not None or part is None, a.text
                else:
                    assert (t.object, t.part) == (category, part), (a.text, t.object, t.part)


def test_draws_are_deterministic_and_use_heldout_words_only_at_test():
    a, b = draw("mug", "handle", 3), draw("mug", "handle", 3)
    assert a == b and not a.heldout_words
    test = [draw("mug", "handle", s, "test") for s in range(60)]
    assert any(x.heldout_words for x in test) and not all(x.heldout_words for x in test)
    with pytest.raises(InvalidInputError):
        asks("mug", "handle", "train")
