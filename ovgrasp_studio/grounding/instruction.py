"""Instruction → target phrase: which object, which part, which instance.

The paper parses instructions with an LLM; here a deterministic rule-based parser over the
vocabulary in ``vocabulary.py`` sits behind the ``InstructionParser`` protocol, so an LLM
parser can be registered with ``register_parser`` and chosen by name in ``make_parser``.

Forms read (any verb, any politeness words around them):
  "grasp the mug by its handle"      object + "by/at/on/from/around (the|its) <part>"
  "the handle of the mug"            "<part> of (the) <object>"
  "grab the left mug's handle"       "<object>'s <part>", relation before the object
  "the mug handle"                   "<object> <part>" compound
  "take the box"                     object only (part None)
  "the bottle on the left"           relations: left, right, front, back, nearest, largest
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass
from typing import Callable, Protocol, runtime_checkable

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.vocabulary import DETERMINERS, PART_PREPOSITIONS, RELATIONS, VOCABULARY


@dataclass(frozen=True)
class TargetPhrase:
    object: str                 # canonical category, e.g. "mug"
    part: str | None            # canonical part of that category, e.g. "handle"; None = whole object
    relation: str | None        # left | right | front | back | nearest | largest | None
    raw: str                    # the instruction as typed

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "TargetPhrase":
        return cls(object=d["object"], part=d.get("part"), relation=d.get("relation"), raw=d.get("raw", ""))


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
        part_spans = self._part_positions(tokens, mentions)

        objects = [m for m in mentions if m.category and m.start not in part_spans]
        parts = [m for m in mentions if m.parts and m.start in part_spans]
        relations = sorted({m.relation for m in mentions if m.relation})
        unknown_part = part_spans.get("unknown")

        categories = list(dict.fromkeys(m.category for m in objects))
        if len(categories) > 1:
            raise InvalidInputError(
                f"found several objects in {text!r}: {', '.join(repr(c) for c in categories)}; "
                "name the one object to grasp", hint=self._forms_hint())
        if not categories:
            any_part = next((m for m in mentions if m.parts), None)
            found = f"found the part {any_part.text!r} but no object" if any_part else "found no object I know"
            raise InvalidInputError(f"{found} in {text!r}", hint=self._forms_hint())
        category = categories[0]
        known_parts = ", ".join(self.vocabulary[category]["parts"])

        part = None
        if parts:
            resolved = []
            for m in parts:
                if category not in m.parts:
                    raise InvalidInputError(
                        f"found the object {category!r} and the word {m.text!r}, but {m.text!r} is not a part "
                        f"of a {category}; its parts are {known_parts}", hint=self._forms_hint())
                resolved.append(m.parts[category])
            if len(set(resolved)) > 1:
                raise InvalidInputError(
                    f"found the object {category!r} with several parts ({', '.join(dict.fromkeys(resolved))}); "
                    "name one part", hint=self._forms_hint())
            part = resolved[0]
        elif unknown_part is not None:
            raise InvalidInputError(
                f"found the object {category!r} but no part I know in {unknown_part!r}; "
                f"a {category}'s parts are {known_parts}", hint=self._forms_hint())

        if len(relations) > 1:
            raise InvalidInputError(
                f"found the object {category!r} with several relations ({', '.join(relations)}); use one",
                hint=self._forms_hint())
        return TargetPhrase(object=category, part=part, relation=relations[0] if relations else None, raw=text)

    def _part_positions(self, tokens: list[str], mentions: list[_Mention]) -> dict:
        """Start indices of mentions standing where a part goes; "unknown" → text of an unreadable
        "by ..." clause."""
        by_start = {m.start: m for m in mentions}
        covered = {i for m in mentions for i in range(m.start, m.end)}
        positions: dict = {}

        def next_content(i: int) -> int:
            while i < len(tokens) and tokens[i] in DETERMINERS:
                i += 1
            return i

        for i, tok in enumerate(tokens):
            if tok in PART_PREPOSITIONS and i not in covered:            # "by its handle"
                j = next_content(i + 1)
                m = by_start.get(j)
                if m is not None and m.parts:
                    positions[j] = m
                elif m is None and tok == "by":
                    positions.setdefault("unknown", " ".join(tokens[i:]) or tok)
        for k, m in enumerate(mentions):
            if not m.parts:
                continue
            if m.start > 0 and tokens[m.start - 1] == "'s":              # "mug's handle"
                positions[m.start] = m
            if m.end < len(tokens) and tokens[m.end] == "of":            # "handle of the mug"
                after = by_start.get(next_content(m.end + 1))
                if after is not None and after.category:
                    positions[m.start] = m
            prev = mentions[k - 1] if k > 0 else None                     # "mug handle"
            if prev is not None and prev.category and prev.end == m.start and prev.start not in positions:
                positions[m.start] = m
            if prev is not None and prev.start in positions:             # "the handle and the rim"
                between = [t for t in tokens[prev.end:m.start] if t not in DETERMINERS]
                if between in (["and"], ["or"]):
                    positions[m.start] = m
        return positions

    def _forms_hint(self) -> str:
        objects = ", ".join(self.vocabulary)
        return ("write e.g. 'grasp the mug by its handle', 'the handle of the mug', 'the left mug's handle' "
                f"or 'take the box'; objects: {objects}; relations: {', '.join(RELATIONS)}")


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
