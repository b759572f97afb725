"""Markdown tables for the dataset card (data/grasps/README.md), computed from the files.

    python -c "from ovgrasp_studio.datagen.card import card_tables; print(card_tables('data/grasps'))"
"""

from __future__ import annotations

from collections import Counter, defaultdict

import numpy as np

from ovgrasp_studio.datagen.dataset import SPLITS, finished_instances, read_instance, read_manifest
from ovgrasp_studio.simulation.outcome import REASONS


def _table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def count_table(root) -> str:
    """Instances, positives (antipodal / perturbed), negatives, trials and CPU time per split and category."""
    manifest = read_manifest(root)
    rows, sums = [], defaultdict(lambda: np.zeros(7))
    for e in manifest["instances"]:
        key = (e["split"], e["name"].split("/")[0])
        sums[key] += [1, e["positives"], e["antipodal_positives"], e["positives"] - e["antipodal_positives"],
                      e["negatives"], e["trials"], e["seconds"]]
    order = {s: i for i, s in enumerate(SPLITS)}
    for (split, cat), v in sorted(sums.items(), key=lambda kv: (order[kv[0][0]], kv[0][1])):
        rows.append([split, cat, int(v[0]), int(v[1]), f"{int(v[2])} / {int(v[3])}", int(v[4]), int(v[5]),
                     f"{v[6] / 60:.1f}"])
    for split in SPLITS:
        tot = sum((v for (s, _), v in sums.items() if s == split), np.zeros(7))
        if tot[0]:
            rows.append([f"**{split}**", "all", int(tot[0]), int(tot[1]), f"{int(tot[2])} / {int(tot[3])}", int(tot[4]),
                         int(tot[5]), f"{tot[6] / 60:.1f}"])
    return _table(["split", "category", "instances", "positives", "antipodal / perturbed positives", "negatives",
                   "trials", "worker minutes"], rows)


def _per_category(root):
    out = defaultdict(list)
    for split, name in finished_instances(root):
        out[name.split("/")[0]].append(read_instance(root, split, name))
    return dict(sorted(out.items()))


def reason_table(root) -> str:
    """Trial outcomes per category (all splits), separately for antipodal and perturbed candidates."""
    rows = []
    for cat, items in _per_category(root).items():
        for kind, label in ((0, "antipodal"), (1, "perturbed")):
            c = Counter()
            for g in items:
                c.update(int(r) for r in g.reason[g.kind == kind])
            n = sum(c.values())
            rows.append([cat, label, n] + [f"{100 * c[i] / n:.0f}%" if n else "-" for i in range(len(REASONS))])
    return _table(["category", "candidates", "trials", *REASONS], rows)


def part_table(root) -> str:
    """Which parts the two fingers touched in the held grasps (all splits), most common pairs first."""
    rows = []
    for cat, items in _per_category(root).items():
        c, total = Counter(), 0
        for g in items:
            for a, b in g.finger_parts[g.label == 1]:
                names = sorted(g.part_names[i] if i >= 0 else "none" for i in (a, b))
                c["+".join(names) if names[0] != names[1] else names[0]] += 1
                total += 1
        rows.append([cat, total, ", ".join(f"{k} {100 * v / total:.0f}%" for k, v in c.most_common(5))])
    return _table(["category", "held grasps", "parts under the fingers"], rows)


def card_tables(root) -> str:
    return "\n\n".join(["### Counts", count_table(root), "### Trial outcomes", reason_table(root),
                        "### Parts touched by held grasps", part_table(root)])
