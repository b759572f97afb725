"""Picking the named object among the clusters on the table (grounding/naming.py), on validation scenes.

    .venv/bin/python benchmarks/bench_naming.py [--scenes 40] [--seed 0] [--split val]

Each scene: 2-4 objects of distinct seen categories, from the split's instances (validation,
020-039, for the choices), placed and rendered as the pipeline's default observation (label-
free materials, the depth sensor model), then segmented by the pipeline's rule; in half the
scenes a second instance of one of the categories stands there too (the relation's case).
Every category in the scene is asked by name. Ground truth is used for the evaluation only
(each cluster's majority object).

Figures, per n_views (NAMING_VIEWS is chosen here):
  top1               a category standing there once: the best-scoring cluster is it
  chance             the mean of 1 / clusters over those asks
  group@margin       a category standing there twice: the clusters within the margin of the
                     best are exactly its two instances (what a relation then chooses among);
                     also the share of once-asks whose group is the one right cluster
Writes benchmarks/results/naming.json and naming.md.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy)

import argparse
import sys
import time

import numpy as np

from common import RESULTS, command_line, machine_info  # noqa: E402

from ovgrasp_studio.atomic import write_json, write_text  # noqa: E402
from ovgrasp_studio.errors import InvalidInputError  # noqa: E402
from ovgrasp_studio.grounding.instruction import TargetPhrase  # noqa: E402
from ovgrasp_studio.grounding.naming import NAMING_SIZE, cluster_embedding  # noqa: E402
from ovgrasp_studio.grounding.scorer import encode_target, make_scorer  # noqa: E402
from ovgrasp_studio.objects.library import list_objects  # noqa: E402
from ovgrasp_studio.objects.splits import HELDOUT_CATEGORIES  # noqa: E402
from ovgrasp_studio.perception.depth_noise import SENSOR  # noqa: E402
from ovgrasp_studio.perception.observe import observe  # noqa: E402
from ovgrasp_studio.perception.segment_scene import NAME_MARGIN, segment_scene  # noqa: E402

VIEWS = (1, 2, 4)
MARGINS = (0.02, 0.05, 0.1)


def scene_names(rng, pool: dict[str, list[str]], twin: bool) -> list[str]:
    cats = sorted(pool)
    m = int(rng.integers(2, 5))
    chosen = [str(c) for c in rng.choice(cats, size=m, replace=False)]
    names = [str(rng.choice(pool[c])) for c in chosen]
    if twin:
        c = chosen[0]
        names.append(str(rng.choice([n for n in pool[c] if n not in names])))
    return names[:4]


def measure(names: list[str], seed: int, scorer, text: dict) -> dict:
    obs = observe(names, seed=seed, n_points=None, depth_noise=SENSOR, scene_cloud=True)
    cloud = obs.cloud
    seg = segment_scene(cloud.points, seed=seed, colors=cloud.colors)
    truth = []
    for k in range(len(seg.clusters)):
        ids = cloud.object_id[seg.labels == k]
        truth.append(int(np.bincount(ids[ids >= 0]).argmax()) if (ids >= 0).any() else -1)
    cats = [n.split("/")[0] for n in names]
    row = {"objects": names, "seed": seed, "clusters": len(seg.clusters), "asks": []}
    scores = {}
    for nv in VIEWS:
        emb = np.stack([cluster_embedding(scorer, cloud.points[seg.labels == k], cloud.colors[seg.labels == k],
                                          n_views=nv) for k in range(len(seg.clusters))])
        scores[nv] = {c: (text[c] @ emb.T).round(4).tolist() for c in dict.fromkeys(cats)}
    for c in dict.fromkeys(cats):
        right = [k for k, t in enumerate(truth) if t >= 0 and cats[t] == c]
        row["asks"].append({"category": c, "count": cats.count(c), "right_clusters": right,
                            "scores": {str(nv): scores[nv][c] for nv in VIEWS}})
    return row


def summarise(rows: list[dict]) -> dict:
    out = {}
    for nv in VIEWS:
        once = [(a, r) for r in rows for a in r["asks"] if a["count"] == 1 and a["right_clusters"]]
        twice = [(a, r) for r in rows for a in r["asks"] if a["count"] == 2 and len(a["right_clusters"]) == 2]
        top1 = [int(np.argmax(a["scores"][str(nv)])) in a["right_clusters"] for a, _ in once]
        entry = {"top1": round(float(np.mean(top1)), 4) if top1 else None, "n_once": len(once),
                 "chance": round(float(np.mean([1 / r["clusters"] for _, r in once])), 4) if once else None,
                 "n_twice": len(twice)}
        for m in MARGINS:
            def group(a):
                s = np.asarray(a["scores"][str(nv)])
                return set(np.flatnonzero(s >= s.max() - m).tolist())
            entry[f"twice_group_exact@{m}"] = round(float(np.mean([group(a) == set(a["right_clusters"])
                                                                    for a, _ in twice])), 4) if twice else None
            entry[f"once_group_exact@{m}"] = round(float(np.mean([group(a) == set(a["right_clusters"])
                                                                   for a, _ in once])), 4) if once else None
        out[str(nv)] = entry
    return out


def markdown(result: dict) -> str:
    lines = ["# Picking the named object (grounding/naming.py)", "",
             f"`{result['command']}` on {result['machine'].get('cpu', '?')}; {result['scenes']} scenes of the "
             f"{result['split']} split, {result['minutes']} min. Scorer: {result['scorer']}; shipped "
             f"NAMING_VIEWS / NAME_MARGIN at this commit: {result['naming_views']} / {result['name_margin']}.", "",
             "| views | top-1 (once) | chance | n | " + " | ".join(f"group exact, twice @{m}" for m in MARGINS)
             + " | " + " | ".join(f"group exact, once @{m}" for m in MARGINS) + " | n twice |",
             "|---" * (4 + 2 * len(MARGINS) + 1) + "|"]
    for nv, e in result["summary"].items():
        lines.append(f"| {nv} | {e['top1']} | {e['chance']} | {e['n_once']} | "
                     + " | ".join(str(e[f'twice_group_exact@{m}']) for m in MARGINS) + " | "
                     + " | ".join(str(e[f'once_group_exact@{m}']) for m in MARGINS) + f" | {e['n_twice']} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--split", default="val", choices=("val", "test"))
    args = ap.parse_args()
    scorer = make_scorer("offline")
    pool: dict[str, list[str]] = {}
    for info in list_objects(split=args.split):
        if info.category not in HELDOUT_CATEGORIES:
            pool.setdefault(info.category, []).append(info.name)
    text = {c: encode_target(scorer, TargetPhrase(object=c, part=None, relation=None, raw=c)) for c in pool}
    rng = np.random.default_rng(args.seed)
    rows, started = [], time.perf_counter()
    unplaced = 0
    while len(rows) < args.scenes:
        names = scene_names(rng, pool, twin=bool(len(rows) % 2))
        try:
            rows.append(measure(names, int(rng.integers(0, 2**31 - 1)), scorer, text))
        except InvalidInputError:          # four large objects may not fit on the table: draw again
            unplaced += 1
            continue
        print(f"scene {len(rows) - 1}: {names}, {rows[-1]['clusters']} clusters", file=sys.stderr, flush=True)
    result = {"command": command_line(), "machine": machine_info(), "split": args.split, "scenes": len(rows),
              "scorer": "offline", "naming_views": None, "name_margin": NAME_MARGIN, "image_size": NAMING_SIZE,
              "redrawn_unplaceable": unplaced, "minutes": round((time.perf_counter() - started) / 60, 2), "summary": summarise(rows), "rows": rows}
    from ovgrasp_studio.grounding.naming import NAMING_VIEWS

    result["naming_views"] = NAMING_VIEWS
    name = "naming" if args.split == "val" else f"naming-{args.split}"
    write_json(RESULTS / f"{name}.json", result)
    write_text(RESULTS / f"{name}.md", markdown(result))
    print(markdown(result))


if __name__ == "__main__":
    main()
