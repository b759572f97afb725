"""Instruction parser: canonical names from synonyms, relations, and errors that say what was read."""

import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.instruction import (
    InstructionParser, RuleBasedParser, TargetPhrase, make_parser, parse_instruction, part_prompt, register_parser,
)
from ovgrasp_studio.grounding.vocabulary import VOCABULARY

CASES = [
    ("hold the grip of the mug", "mug", "handle", None),
    ("grasp the mug by its handle", "mug", "handle", None),
    ("pick up the hammer by the head", "hammer", "head", None),
    ("hold the bottle by the neck", "bottle", "neck", None),
    ("grab the left mug's handle", "mug", "handle", "left"),
    ("take the box", "box", None, None),
    ("grasp the T-shaped part by the stem", "tshape", "stem", None),
    ("Grasp the cup by the grip.", "mug", "handle", None),
    ("grab the top of the bottle", "bottle", "cap", None),
    ("open the lid of the box", "box", "lid", None),
    ("hold the knife by the blade", "knife", "blade", None),
    ("hold the scissors by the handle", "scissors", "handles", None),   # category-specific plural part
    ("the scissors\u2019 blades", "scissors", "blades", None),
    ("grasp the pan by the pan", "pan", "pan", None),                   # same word as object and part
    ("grasp the frying pan by its handle", "pan", "handle", None),
    ("the tee by its bar", "tshape", "bar", None),
    ("grasp the t-shape by the crossbar", "tshape", "bar", None),
    ("the mug handle", "mug", "handle", None),
    ("pick up the spatula by the head", "spatula", "blade", None),       # a spatula's head is its blade
    ("grasp the rightmost mug by the rim", "mug", "rim", "right"),
    ("the mug on the left", "mug", None, "left"),
    ("grasp the mug in front", "mug", None, "front"),
    ("the mug at the back by its handle", "mug", "handle", "back"),
    ("the nearest bottle", "bottle", None, "nearest"),
    ("the closest cup", "mug", None, "nearest"),
    ("the biggest box", "box", None, "largest"),
    ("grasp the knife near the handle", "knife", "handle", None),
    ("Grasp the chef's knife by the haft", "knife", "handle", None),
    ("please carefully pick up one of the mugs by the handle", "mug", "handle", None),
]


@pytest.mark.parametrize("text,obj,part,relation", CASES)
def test_parses_canonical_names(text, obj, part, relation):
    t = parse_instruction(text)
    assert (t.object, t.part, t.relation, t.raw) == (obj, part, relation, text)


OPEN = [   # open vocabulary: words the vocabulary does not know pass through verbatim, no part is dropped
    ("lift the samovar using its handle", "samovar", "handle", False, False),
    ("grab the hammer by the heavy end", "hammer", "heavy end", True, False),
    ("the spout of the mug", "mug", "spout", True, False),
    ("grasp the mug near the spout", "mug", "spout", True, False),
    ("grasp the knob of the pan", "pan", "knob", True, False),
    ("grasp the mug by the wing", "mug", "wing", True, False),
    ("grasp the mug by its cap", "mug", "cap", True, False),        # a bottle's part, not a mug's: verbatim
    ("the samovar spout", "samovar", "spout", False, False),
    ("hold the oil can near the spout", "oil can", "spout", False, False),
    ("grasp the handle", "object", "handle", False, False),         # no object named: the scene's target
    ("hold the skillet by its long grip", "pan", "handle", True, True),
]


@pytest.mark.parametrize("text,obj,part,object_known,part_known", OPEN)
def test_unknown_words_pass_through_and_no_part_is_dropped(text, obj, part, object_known, part_known):
    t = parse_instruction(text)
    assert (t.object, t.part, t.object_known, t.part_known) == (obj, part, object_known, part_known)


def test_modifiers_and_references_are_kept_for_the_record():
    t = parse_instruction("hold the skillet by its long grip")
    assert t.passed_through == ("long",)
    t = parse_instruction("grasp the mug near the bowl by its handle")
    assert (t.object, t.part, t.reference) == ("mug", "handle", "bowl")
    assert parse_instruction("the pan near the bowl").part == "pan"      # a pan's bowl is its own part
    assert TargetPhrase.from_dict(t.to_dict()) == t
    old = {"object": "mug", "part": "handle", "relation": None, "raw": "x"}   # a parse stage of an older session
    assert TargetPhrase.from_dict(old).part_known is True


@pytest.mark.parametrize("text,understood", [
    ("grasp the mug by its", "ends where its part should be named"),
    ("grasp the mug by the handle and the rim", "several parts"),
    ("the left nearest mug", "several relations (left, nearest)"),
    ("hello robot", "found no object or part named"),
    ("grasp it", "found no object or part named"),
    ("   ", "empty"),
])
def test_unreadable_instructions_say_what_was_understood(text, understood):
    with pytest.raises(InvalidInputError) as err:
        parse_instruction(text)
    assert understood in err.value.message
    assert "grasp the mug by its handle" in err.value.hint or "name the part" in err.value.hint


def test_deterministic_and_json_round_trip():
    a = parse_instruction("grab the left mug's handle")
    assert a == parse_instruction("grab the left mug's handle")
    assert TargetPhrase.from_dict(a.to_dict()) == a


def test_part_prompt():
    assert part_prompt(parse_instruction("grasp the mug by its handle")) == "the handle of a mug"
    assert part_prompt(parse_instruction("take the box")) == "a box"
    assert part_prompt(parse_instruction("grasp the tee by the stem")) == "the stem of a T-shaped part"


def test_every_vocabulary_part_word_resolves_in_its_category():
    parser = RuleBasedParser()
    for cat, entry in VOCABULARY.items():
        for part, (_display, aliases) in entry["parts"].items():
            for alias in aliases:
                t = parser.parse(f"grasp the {entry['aliases'][0]} by the {alias}")
                assert (t.object, t.part) == (cat, part), alias


def test_ambiguous_vocabulary_is_rejected():
    bad = {"mug": {"display": "mug", "aliases": ["mug"],
                   "parts": {"handle": ("handle", ["grip"]), "body": ("body", ["grip"])}}}
    with pytest.raises(ValueError, match="names two parts"):
        RuleBasedParser(vocabulary=bad)


def test_factory_and_plugin():
    assert isinstance(make_parser("rules"), InstructionParser)
    with pytest.raises(InvalidInputError, match="unknown instruction parser"):
        make_parser("gpt")

    class Fixed:
        def parse(self, text):
            return TargetPhrase("box", None, None, text)

    register_parser("fixed-test", Fixed)
    assert make_parser("fixed-test").parse("anything").object == "box"


def test_vocabulary_names_exactly_the_library_categories_and_parts():
    from ovgrasp_studio.objects.library import categories

    assert {c: set(p) for c, p in categories().items()} == {c: set(e["parts"]) for c, e in VOCABULARY.items()}


def test_the_committed_instruction_bank_is_read_whole_without_dropping_a_part():
    """benchmarks/data/instructions.json: >= 300 instructions in many styles, annotated by template."""
    import json
    from pathlib import Path

    bank = json.loads((Path(__file__).resolve().parents[1] / "benchmarks/data/instructions.json").read_text())
    rows = bank["instructions"]
    assert len(rows) >= 300 and sum(not r["object_known"] for r in rows) >= 100
    parser = RuleBasedParser()
    parsed = [parser.parse(r["text"]) for r in rows]           # every one is accepted
    assert not [r["text"] for r, t in zip(rows, parsed) if r["part"] is not None and t.part is None]
    exact = sum((t.object, t.part) == (r["object"], r["part"]) for r, t in zip(rows, parsed))
    assert exact / len(rows) >= 0.95


def test_the_offline_scorer_says_which_phrases_it_never_learned():
    from ovgrasp_studio.grounding.familiarity import FAMILIAR_SIMILARITY, familiarity
    from ovgrasp_studio.grounding.scorer import make_scorer

    scorer = make_scorer("offline")
    known = familiarity(scorer, "the handle of a mug")
    assert known["familiar"] and known["nearest"][0]["concept"] == "the handle of a mug"
    unseen = familiarity(scorer, "the canopy of an umbrella")
    assert not unseen["familiar"] and unseen["similarity"] < FAMILIAR_SIMILARITY
    assert len(unseen["nearest"]) == 3 and unseen["nearest"][0]["similarity"] >= unseen["nearest"][1]["similarity"]
