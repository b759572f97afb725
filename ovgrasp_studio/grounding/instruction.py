"""Instruction → target phrase: which object, which part, which instance. Open vocabulary.

The paper parses instructions with an LLM; here a deterministic rule-based parser sits
behind the ``InstructionParser`` protocol, so an LLM parser can be registered with
``register_parser`` and chosen by name in ``make_parser``.

The parser reads the *structure* of an instruction, not a closed list of objects: any noun
phrase can be the object and any noun phrase the part. The vocabulary (``vocabulary.py``) only
normalises the synonyms it knows ("cup" -> mug, "grip" -> a mug's handle); every other word
passes through verbatim to the scorer ("the kettle by its spout" -> object "kettle", part
"spout"), and the result says which words matched and which passed through. No part is ever
dropped: if the text names one, the target has one.

Forms read (any verb, any politeness around them):
  "grasp the mug by its handle"        object + "by/at/on/from/around/near/using/with <part>"
  "the handle of the mug"              "<part> of (the) <object>"
  "grab the left mug's handle"         "<object>'s <part>", relation before the object
  "the mug handle", "the kettle spout" "<object> <part>" compound (a known or common part word last)
  "take the box"                       object only (part None)
  "grasp the handle"                   part only: the object is whatever the scene's target is
  "the bottle on the left"             relations: left, right, front, back, nearest, largest, smallest
  "the mug next to the bowl"           the first object is the target; the other is a reference
A text with no noun phrase at all is an error that says so.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass
from typing import Callable, Protocol, runtime_checkable

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.vocabulary import (COMMON_PARTS, DETERMINERS, FILLER, PART_PREPOSITIONS, REFERENCE_WORDS,
                                                 RELATIONS, VOCABULARY)

GENERIC_OBJECT = "object"         # "grasp the handle": the scene's target instance, whatever it is
TRAILING = {"please", "now", "thanks", "carefully", "gently", "firmly", "slowly", "quickly", "for", "me", "up", "it"}


@dataclass(frozen=True)
class TargetPhrase:
    object: str                 # canonical category ("mug") or, unknown, the words as typed ("kettle")
    part: str | None            # canonical part ("handle") or the words as typed ("heavy end"); None = whole
    relation: str | None        # left | right | front | back | nearest | largest | smallest | None
    raw: str                    # the instruction as typed
    object_known: bool = True   # the object words matched the vocabulary (False: passed through)
    part_known: bool | None = None   # the same for the part (None: no part)
    passed_through: tuple[str, ...] = ()   # words kept verbatim or as modifiers, for the record
    reference: str | None = None     # another object named for reference ("next to the bowl")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["passed_through"] = list(self.passed_through)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "TargetPhrase":
        return cls(object=d["object"], part=d.get("part"), relation=d.get("relation"), raw=d.get("raw", ""),
                   object_known=d.get("object_known", True),
                   part_known=d.get("part_known", None if d.get("part") is None else True),
                   passed_through=tuple(d.get("passed_through", ())), reference=d.get("reference"))


@runtime_checkable
class InstructionParser(Protocol):
    def parse(self, text: str) -> TargetPhrase: ...


def part_prompt(target: TargetPhrase, vocabulary: dict = VOCABULARY) -> str:
    """The phrase the vision-language scorer encodes: "the handle of a mug", or "a mug"."""
    entry = vocabulary.get(target.object)
    obj = entry["display"] if entry else target.object
    article = "an" if obj[:1].lower() in "aeiou" else "a"
    if target.part is None:
        return f"{article} {obj}"
    part = entry["parts"][target.part][0] if entry and target.part in entry["parts"] else target.part
    return f"the {part} of {article} {obj}"


# --------------------------------------------------------------------------- text → tokens

def _normalise(text: str) -> list[str]:
    """Lowercase word tokens; hyphens become spaces and a possessive becomes the token "'s"."""
    text = text.lower().replace("\u2019", "'").replace("\u2018", "'").replace("-", " ")
    text = re.sub(r"(\w)'s\b", r"\1 's", text)
    text = re.sub(r"(\w)s'(\s|$)", r"\1s 's\2", text)      # plural possessive: "scissors' blades"
    text = re.sub(r"[^\w' ]+", " ", text)
    return [t for t in text.split() if t != "'"]


def _plural(word: str) -> str:
    if word.endswith("fe"):
        return word[:-2] + "ves"
    if word.endswith(("s", "x", "ch", "sh")):
        return word + "es"
    return word + "s"


@dataclass(frozen=True)
class _Mention:
    start: int
    end: int                            # exclusive token index
    text: str
    category: str | None                # the object this span names, if any
    parts: dict[str, str]               # category -> part this span names
    relation: str | None


class _Lexicon:
    """Alias token tuples → meanings, for longest-match scanning."""

    def __init__(self, vocabulary: dict, relations: dict):
        self.objects: dict[tuple, str] = {}
        self.parts: dict[tuple, dict[str, str]] = {}
        self.relations: dict[tuple, str] = {}
        for cat, entry in vocabulary.items():
            for alias in entry["aliases"] + [cat]:
                for key in self._forms(alias):
                    self._put(self.objects, key, cat, f"object alias {alias!r}")
            for part, (_display, aliases) in entry["parts"].items():
                for alias in aliases + [part]:
                    for key in self._forms(alias):
                        meanings = self.parts.setdefault(key, {})
                        if meanings.get(cat, part) != part:
                            raise ValueError(f"vocabulary: {alias!r} names two parts of {cat}")
                        meanings[cat] = part
        for rel, aliases in relations.items():
            for alias in aliases:
                self._put(self.relations, tuple(_normalise(alias)), rel, f"relation {alias!r}")
        self.max_len = max(len(k) for k in (*self.objects, *self.parts, *self.relations))

    @staticmethod
    def _forms(alias: str) -> list[tuple]:
        tokens = _normalise(alias)
        return [tuple(tokens), tuple(tokens[:-1] + [_plural(tokens[-1])])]

    @staticmethod
    def _put(table: dict, key: tuple, value: str, what: str) -> None:
        if table.get(key, value) != value:
            raise ValueError(f"vocabulary: {what} is ambiguous ({table[key]} vs {value})")
        table[key] = value

    def scan(self, tokens: list[str]) -> list[_Mention]:
        mentions, i = [], 0
        while i < len(tokens):
            for n in range(min(self.max_len, len(tokens) - i), 0, -1):
                key = tuple(tokens[i:i + n])
                if key in self.objects or key in self.parts or key in self.relations:
                    mentions.append(_Mention(i, i + n, " ".join(key), self.objects.get(key),
                                             dict(self.parts.get(key, {})), self.relations.get(key)))
                    i += n
                    break
            else:
                i += 1
        return mentions


# --------------------------------------------------------------------------- the parser

class RuleBasedParser:
    """Deterministic keyword-and-pattern parser over a vocabulary (see module docstring)."""

    def __init__(self, vocabulary: dict = VOCABULARY, relations: dict = RELATIONS):
        self.vocabulary = vocabulary
        self.lexicon = _Lexicon(vocabulary, relations)

    def parse(self, text: str) -> TargetPhrase:
        if not isinstance(text, str) or not text.strip():
            raise InvalidInputError("the instruction is empty", hint=self._forms_hint())
        tokens = _normalise(text)
        mentions = self.lexicon.scan(tokens)
        covered = {i for m in mentions for i in range(m.start, m.end)}
        relations = list(dict.fromkeys(m.relation for m in mentions if m.relation))
        if len(relations) > 1:
            raise InvalidInputError(f"found several relations ({', '.join(relations)}) in {text!r}; use one",
                                    hint=self._forms_hint())
        relation_tokens = {i for m in mentions if m.relation for i in range(m.start, m.end)}
        words = [(i, t) for i, t in enumerate(tokens) if i not in relation_tokens]
        object_span, part_span, reference_span = self._structure(words, covered)
        obj_tokens, part_tokens = self._np(object_span, leading=True), self._np(part_span)
        reference = " ".join(self._np(reference_span, leading=True)) or None
        if part_span is not None and not part_tokens:
            raise InvalidInputError(f"{text!r} ends where its part should be named",
                                    hint="name the part, e.g. 'grasp the mug by its handle'")
        if not obj_tokens and not part_tokens:
            raise InvalidInputError(f"found no object or part named in {text!r}", hint=self._forms_hint())
        if part_tokens and any(t in ("and", "or") for t in part_tokens):
            named = " ".join(part_tokens)
            raise InvalidInputError(f"found several parts ({named}); name one part", hint=self._forms_hint())
        if part_span is None and obj_tokens:
            obj_tokens, part_tokens = self._compound(obj_tokens)
        category, object_known, obj_rest = self._object(obj_tokens, part_tokens)
        if category is None:                          # "grasp the handle": only a part is named
            category, object_known, part_tokens, obj_rest = GENERIC_OBJECT, False, obj_tokens, []
        part, part_known, part_rest = self._part(category if object_known else None, part_tokens)
        passed = (*obj_rest, *part_rest)
        return TargetPhrase(object=category, part=part, relation=relations[0] if relations else None, raw=text,
                            object_known=object_known, part_known=part_known, passed_through=passed,
                            reference=reference)

    # --- structure: which words are the object, the part, a reference ---------------------
    def _structure(self, words: list[tuple[int, str]], covered: set[int]):
        """(object, part, reference) token lists (None: not named) from the function words."""
        toks = [t for _, t in words]
        free = [i not in covered for i, _ in words]          # a structural word not inside a known name
        part_at = ref_at = None
        for k, tok in enumerate(toks):
            if not free[k]:
                continue
            near_object = tok == "near" and self._names_object(toks[k + 1:], toks[:k])
            if part_at is None and tok in PART_PREPOSITIONS and not near_object \
                    and not (tok == "with" and not self._np(toks[k + 1:])):
                part_at = k                                    # "mug by its handle", "near the spout"
            elif ref_at is None and tok in REFERENCE_WORDS and (tok != "near" or near_object):
                ref_at = k                                     # "the mug next to the bowl"
        if part_at is not None or ref_at is not None:
            cuts = sorted(k for k in (part_at, ref_at) if k is not None) + [len(toks)]
            after = {k: toks[k + 1:cuts[cuts.index(k) + 1]] for k in cuts[:-1]}
            return (toks[:cuts[0]], None if part_at is None else after[part_at],
                    None if ref_at is None else after[ref_at])
        for k, tok in enumerate(toks):                        # "the left mug's handle"
            if tok == "'s" and free[k]:
                return toks[:k], toks[k + 1:], None
        for k, tok in enumerate(toks):                        # "the handle of the mug" ("one of the mugs" is not)
            if tok == "of" and free[k] and self._np(toks[:k], leading=True):
                return toks[k + 1:], self._np(toks[:k], leading=True), None
        return toks, None, None

    def _names_object(self, tokens: list[str], head: list[str]) -> bool:
        """Do the words up to the next preposition name another object, not a part of the one in
        ``head``? "the mug near the bowl" (another object) vs "the pan near the bowl" (its part)."""
        stop = next((j for j, t in enumerate(tokens) if t in PART_PREPOSITIONS or t in REFERENCE_WORDS), len(tokens))
        mentions = self.lexicon.scan(self._np(tokens[:stop]))
        head_category = next((m.category for m in self.lexicon.scan(head) if m.category), None)
        if head_category is None:      # an object we know no parts of: "the spoon near the bowl" keeps its part
            return False
        return any(m.category and head_category not in m.parts for m in mentions)

    def _np(self, tokens: list[str] | None, leading: bool = False) -> list[str]:
        """A noun phrase's content words: determiners (and, leading, the request) and trailing
        politeness stripped."""
        if not tokens:
            return []
        filler = set(FILLER) if leading else set()
        out = list(tokens)
        after_determiner = False
        # a filler word after a determiner is a noun ("hold the grip of the mug": grip is the part)
        while out and (out[0] in DETERMINERS or (out[0] in filler and not after_determiner)):
            after_determiner = after_determiner or out[0] in DETERMINERS
            out.pop(0)
        while out and (out[-1] in TRAILING or out[-1] in DETERMINERS):
            out.pop()
        return out

    def _compound(self, tokens: list[str]) -> tuple[list[str], list[str]]:
        """"the mug handle", "the kettle spout": a trailing part word splits off as the part."""
        objects = [m for m in self.lexicon.scan(tokens) if m.category]
        if objects:
            obj = objects[0]
            after = tokens[obj.end:]
            rest = self.lexicon.scan(after)
            if rest and rest[0].start == 0 and rest[0].end == len(after) and obj.category in rest[0].parts:
                return tokens[:obj.end], after
            return tokens, []
        if len(tokens) >= 2 and tokens[-1] in COMMON_PARTS:
            return tokens[:-1], tokens[-1:]
        return tokens, []

    # --- words -> names --------------------------------------------------------------------
    def _object(self, tokens: list[str], part_tokens: list[str]):
        """(category or the words, matched?, words kept only as modifiers)."""
        if not tokens:
            return None, False, []
        objects = [m for m in self.lexicon.scan(tokens) if m.category]
        if objects:
            m = objects[0]
            return m.category, True, [t for i, t in enumerate(tokens) if not m.start <= i < m.end]
        if not part_tokens and self._is_part_word(tokens):
            return None, False, []
        return " ".join(tokens), False, []

    def _is_part_word(self, tokens: list[str]) -> bool:
        mentions = self.lexicon.scan(tokens)
        return (len(tokens) == 1 and tokens[0] in COMMON_PARTS) or (
            len(mentions) == 1 and mentions[0].parts and not mentions[0].category
            and (mentions[0].start, mentions[0].end) == (0, len(tokens)))

    def _part(self, category: str | None, tokens: list[str]):
        """(canonical part or the words, matched?, modifier words) for the object ``category``."""
        if not tokens:
            return None, None, []
        if category is not None:
            for m in self.lexicon.scan(tokens):
                if category in m.parts:
                    return m.parts[category], True, [t for i, t in enumerate(tokens) if not m.start <= i < m.end]
        return " ".join(tokens), False, []

    def _forms_hint(self) -> str:
        objects = ", ".join(self.vocabulary)
        return ("write e.g. 'grasp the mug by its handle', 'the handle of the mug', 'the left mug's handle' "
                f"or 'take the box'; any object and part words are read (these have synonyms: {objects}); "
                f"relations: {', '.join(RELATIONS)}")


_PARSERS: dict[str, Callable[[], InstructionParser]] = {"rules": RuleBasedParser}


def register_parser(name: str, factory: Callable[[], InstructionParser]) -> None:
    """Plug in another parser (e.g. an LLM-backed one) under a name for make_parser."""
    _PARSERS[name] = factory


def make_parser(name: str = "rules") -> InstructionParser:
    try:
        return _PARSERS[name]()
    except KeyError:
        raise InvalidInputError(f"unknown instruction parser {name!r}",
                                hint=f"choose one of: {', '.join(sorted(_PARSERS))}") from None


def parse_instruction(text: str) -> TargetPhrase:
    """Parse with the default rule-based parser."""
    return _default_parser().parse(text)


_DEFAULT: list[RuleBasedParser] = []


def _default_parser() -> RuleBasedParser:
    if not _DEFAULT:
        _DEFAULT.append(RuleBasedParser())
    return _DEFAULT[0]
