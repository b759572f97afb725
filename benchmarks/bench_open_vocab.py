"""Open vocabulary, measured: the parser over a committed bank of instructions in many styles.

    .venv/bin/python benchmarks/bench_open_vocab.py [--write-bank]

``benchmarks/data/instructions.json`` holds >= 300 instructions, each with the object and part
it names (annotated from the template that wrote it, not by the parser): library objects under
their synonyms, objects the library does not have (kettle, teapot, drill, ...), parts the
vocabulary knows and parts it does not ("heavy end", "spout" of a mug), relations, references
to a second object, politeness and word orders. ``--write-bank`` regenerates it (deterministic).

    accepted            parsed without an error
    silent_part_drops   the text names a part and the target has none (target: 0)
    exact               object and part equal the annotation (canonical names for known words,
                        the words themselves for unknown ones)

Writes the ``parser`` key of benchmarks/results/open_vocab.json (other keys belong to the
grounding and generation measurements of issue 17) and open_vocab_parser.md.

``--familiarity`` also measures grounding/familiarity.py's rule with the shipped offline scorer:
the similarity of a phrase's nearest trained concept, over (a) the held-out-template phrasings
of every trained class (phrasings the scorer was not trained on, of concepts it was: the
threshold is chosen so that at most 5 % of these are called unfamiliar), (b) the held-out
synonyms' phrasings, and (c) the canonical phrases of the held-out categories (how often the
rule fires on them is reported, not chosen on). Key ``familiarity``.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, command_line, machine_info, merge_json  # noqa: E402

from ovgrasp_studio.atomic import write_json, write_text  # noqa: E402
from ovgrasp_studio.errors import OvgraspError  # noqa: E402
from ovgrasp_studio.grounding.instruction import make_parser  # noqa: E402
from ovgrasp_studio.grounding.vocabulary import VOCABULARY  # noqa: E402
from ovgrasp_studio.objects.splits import HELDOUT_SYNONYMS  # noqa: E402

BANK = Path(__file__).resolve().parent / "data" / "instructions.json"

PART_TEMPLATES = {
    "by": "grasp the {o} by its {p}", "of": "the {p} of the {o}", "poss": "grab the {o}'s {p}",
    "using": "pick up the {o} using the {p}", "with": "lift the {o} with its {p}", "at": "hold the {o} at the {p}",
    "near": "grasp the {o} near the {p}", "polite": "could you please pick up the {o} by the {p}?",
    "around": "take the {o} around its {p}", "relation": "the {o} on the left by its {p}",
    "superlative": "grab the biggest {o}'s {p}", "reference": "the {o} next to the plate by its {p}",
    "robot": "robot, carefully lift the {o} from its {p} please",
}
WHOLE_TEMPLATES = {"take": "take the {o}", "pickup": "pick up the {o}", "polite_whole": "please hand me the {o}",
                   "nearest": "grab the nearest {o}"}
# objects the library does not have, with parts
UNKNOWN = {"drill": ["grip", "chuck", "trigger"], "colander": ["handle", "rim"], "whisk": ["handle", "wires"],
           "tongs": ["arms", "tips"], "stapler": ["top", "base"], "umbrella": ["handle", "canopy"],
           "guitar": ["neck", "body"], "remote control": ["buttons", "end"], "thermos": ["lid", "body"],
           "cutting board": ["handle", "edge"], "trowel": ["handle", "blade"], "hairbrush": ["handle", "bristles"],
           "pliers": ["handles", "jaws"], "ice scraper": ["handle", "blade"], "candle holder": ["base", "cup"],
           "corkscrew": ["handle", "worm"], "tennis racket": ["grip", "head"], "funnel": ["spout", "rim"],
           "peeler": ["handle", "blade"], "pepper mill": ["top", "body"]}
ODD_PARTS = {"hammer": ["heavy end"], "mug": ["spout", "logo"], "pan": ["knob"], "box": ["corner"],
             "bottle": ["label"], "knife": ["spine"]}


def _bank() -> list[dict]:
    rows = []

    def add(text, template, obj, part, known_obj):
        rows.append({"text": text, "template": template, "object": obj, "part": part, "object_known": known_obj})

    for category, entry in VOCABULARY.items():
        synonyms = [a for a in entry["aliases"] if "'" not in a][:3]
        parts = list(entry["parts"].items())
        for s_i, synonym in enumerate(synonyms):
            for name, template in WHOLE_TEMPLATES.items():
                if (s_i + len(name)) % 2 == 0:
                    add(template.format(o=synonym), name, category, None, True)
            for p_i, (part, (_display, aliases)) in enumerate(parts):
                word = aliases[(s_i + p_i) % len(aliases)]
                for t_i, (name, template) in enumerate(PART_TEMPLATES.items()):
                    if (t_i + s_i + p_i) % 4 == 0:
                        add(template.format(o=synonym, p=word), name, category, part, True)
        for odd in ODD_PARTS.get(category, []):
            for name in ("by", "of", "near"):
                add(PART_TEMPLATES[name].format(o=synonyms[0], p=odd), name, category, odd, True)
    # words the project never saw (objects/splits.py): they pass through verbatim
    for category, per_part in HELDOUT_SYNONYMS.items():
        display = VOCABULARY[category]["display"]
        for part, words in per_part.items():
            for w_i, word in enumerate(words):
                if part is None:
                    add(WHOLE_TEMPLATES["pickup"].format(o=word), "heldout_whole", word, None, False)
                    first = next(iter(VOCABULARY[category]["parts"]))
                    add(PART_TEMPLATES["by"].format(o=word, p=first), "heldout_object", word, first, False)
                else:
                    for name in ("by", "of", "using")[w_i % 2:]:
                        add(PART_TEMPLATES[name].format(o=display, p=word), "heldout_part", category, word, True)
    for obj, parts in UNKNOWN.items():
        for p_i, part in enumerate(parts):
            for t_i, (name, template) in enumerate(PART_TEMPLATES.items()):
                if (t_i + p_i) % 3 == 0:
                    add(template.format(o=obj, p=part), name, obj, part, False)
        add(WHOLE_TEMPLATES["take"].format(o=obj), "take", obj, None, False)
    return rows


def familiarity_figures() -> dict:
    """Nearest-trained-concept similarities of held-out phrasings, held-out synonyms and held-out categories."""
    import numpy as np

    from ovgrasp_studio.grounding.familiarity import FAMILIAR_SIMILARITY, trained_concepts
    from ovgrasp_studio.grounding.scorer import make_scorer
    from ovgrasp_studio.grounding.scorer.prompts import classes, inference_phrases, phrasings
    from ovgrasp_studio.objects.library import categories
    from ovgrasp_studio.objects.splits import HELDOUT_CATEGORIES

    scorer = make_scorer("offline")
    concepts = scorer.encode_text(trained_concepts(scorer)).astype(np.float64)
    concepts /= np.linalg.norm(concepts, axis=1, keepdims=True)

    def best(phrases):               # familiarity.nearest_concepts' similarity, in one batch
        emb = scorer.encode_text(phrases).astype(np.float64)
        emb /= np.linalg.norm(emb, axis=1, keepdims=True)
        return (emb @ concepts.T).max(axis=1)
    groups = {
        "val_templates_of_trained_concepts": [p for c in classes() for p in phrasings(*c, "val")],
        "heldout_synonyms": [p for c in classes() for p in phrasings(*c, "heldout")],
        "heldout_categories": [inference_phrases(c, p)[0] for c in HELDOUT_CATEGORIES if c in categories()
                               for p in (None, *categories()[c])],
    }
    sims = {g: best(phrases) for g, phrases in groups.items() if phrases}
    val = np.sort(sims["val_templates_of_trained_concepts"])
    chosen = float(np.floor(val[int(0.05 * len(val))] * 100) / 100)     # <= 5 % of known concepts flagged
    out = {"threshold_in_code": FAMILIAR_SIMILARITY, "threshold_at_5pct_false_alarms": chosen}
    for g, v in sims.items():
        out[g] = {"n": int(len(v)), "median_similarity": round(float(np.median(v)), 3),
                  "flagged_at_threshold_in_code": round(float((v < FAMILIAR_SIMILARITY).mean()), 3)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write-bank", action="store_true", help="regenerate benchmarks/data/instructions.json")
    ap.add_argument("--familiarity", action="store_true", help="also measure the familiarity rule (loads the scorer)")
    args = ap.parse_args()
    if args.familiarity:
        merge_json(RESULTS / "open_vocab.json", {"familiarity": familiarity_figures() | {"command": command_line()}})
    if args.write_bank or not BANK.exists():
        write_json(BANK, {"instructions": _bank()})
    bank = json.loads(BANK.read_text())["instructions"]
    parser = make_parser("rules")
    failures, drops, wrong = [], [], []
    by_template: Counter = Counter()
    for row in bank:
        try:
            t = parser.parse(row["text"])
        except OvgraspError as exc:
            failures.append({"text": row["text"], "error": exc.message})
            continue
        if row["part"] is not None and t.part is None:
            drops.append(row["text"])
        if (t.object, t.part) != (row["object"], row["part"]):
            wrong.append({"text": row["text"], "want": [row["object"], row["part"]], "got": [t.object, t.part]})
        else:
            by_template[row["template"]] += 1
    templates = Counter(r["template"] for r in bank)
    result = {"total": len(bank), "accepted": len(bank) - len(failures), "silent_part_drops": len(drops),
              "exact": len(bank) - len(failures) - len(wrong), "not_accepted": failures, "dropped": drops,
              "inexact": wrong, "exact_by_template": {k: f"{by_template[k]}/{n}" for k, n in sorted(templates.items())},
              "unknown_objects": sum(not r["object_known"] for r in bank),
              "bank": str(BANK.relative_to(BANK.parents[2])), "command": command_line(), "machine": machine_info()}
    merge_json(RESULTS / "open_vocab.json", {"parser": result})
    lines = ["# Open vocabulary: the parser over the instruction bank", "",
             f"`{result['command']}`, {result['machine']['date']}; {result['total']} instructions "
             f"({result['unknown_objects']} name objects the library does not have).", "",
             f"- accepted: **{result['accepted']} / {result['total']}**",
             f"- silent part drops: **{result['silent_part_drops']}** (target 0)",
             f"- object and part exactly as annotated: **{result['exact']} / {result['total']}**", "",
             "| template | exact |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in result["exact_by_template"].items()]
    if wrong:
        lines += ["", "Inexact (the annotation vs what the parser read):", ""]
        lines += [f"- {w['text']!r}: want {w['want']}, got {w['got']}" for w in wrong[:30]]
    write_text(RESULTS / "open_vocab_parser.md", "\n".join(lines) + "\n")
    print("\n".join(lines[:8]))


if __name__ == "__main__":
    main()
