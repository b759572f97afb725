"""The evaluation protocol's splits, declared once (../shared/evaluation.md, docs/objects.md).

- Instances 000-019 of a category train the weights, 020-039 are the validation split on which
  every threshold, default and training choice is made, 040-059 are the test split (reported
  figures only, never used to choose).
- ``HELDOUT_CATEGORIES`` are never used to train or tune anything (scorer, generator, Q_geo,
  tau_s, proposals, defaults): the zero-shot suite. Training and calibration code asks
  ``seen_categories()``; tests/test_heldout.py proves no training path builds a held-out object.

Chosen to test transfer, not luck: kettle (a spout and a handle; teapot, pitcher and watering
can are seen), cooking pot (two handles and a lid), axe (a tool with a head; hammer seen),
spray bottle (trigger and nozzle: unlike any seen category), wine glass (its "bowl" is not a
bowl object; stem and base), ladle (a long-handled bowl; spoon seen), bucket (a bail handle and
a rim), paintbrush (bristles: a part word no seen category has).

``HELDOUT_SYNONYMS`` are words a user may type that the project never saw: they are in neither
the parser's vocabulary (so they pass through verbatim) nor any training prompt, and are used
only by the test-time phrasing suite (benchmarks/bench_open_vocab.py).
"""

from __future__ import annotations

N_INSTANCES = 60
SPLIT_RANGES = {"train": range(0, 20), "val": range(20, 40), "test": range(40, 60)}
INSTANCE_SPLITS = tuple(SPLIT_RANGES)

HELDOUT_CATEGORIES: tuple[str, ...] = (
    "kettle", "pot", "axe", "spray_bottle", "wineglass", "ladle", "bucket", "paintbrush",
)

# category -> {part (None: the object itself) -> synonyms}
HELDOUT_SYNONYMS: dict[str, dict[str | None, tuple[str, ...]]] = {
    "bottle": {None: ("carafe",), "cap": ("stopper",), "neck": ("throat",)},
    "bowl": {None: ("basin",), "rim": ("brim",)},
    "box": {None: ("carton",), "lid": ("cover",)},
    "mug": {None: ("teacup",), "handle": ("loop",), "rim": ("brim",)},
    "hammer": {None: ("mallet",), "handle": ("helve",)},
    "scissors": {None: ("shears",), "handles": ("bows",)},
    "tshape": {"bar": ("crosspiece",)},
    "pan": {None: ("frypan",), "pan": ("cooking surface",)},
    "spatula": {None: ("egg flip",), "blade": ("paddle",)},
    "knife": {None: ("cleaver",), "handle": ("hilt",)},
}


def split_of(index: int) -> str:
    """"train" (000-019), "val" (020-039) or "test" (040-059)."""
    for name, indices in SPLIT_RANGES.items():
        if index in indices:
            return name
    raise ValueError(f"instance index {index} is outside 0-{N_INSTANCES - 1}")


def is_heldout(category: str) -> bool:
    return category in HELDOUT_CATEGORIES


def seen_categories(categories) -> list[str]:
    """The categories of ``categories`` that training and calibration may read."""
    return [c for c in categories if c not in HELDOUT_CATEGORIES]
