"""Picking the named object among the clusters on the table (grounding/naming.py), on validation scenes.

    .venv/bin/python benchmarks/bench_naming.py [--scenes 40] [--seed 0] [--split val]

Each scene: 2-4 objects of distinct seen categories, from the split's instances (validation,
020-039, for the choices), placed and rendered as the pipeline's default observation (label-
free materials, the depth sensor model), then segmented by the pipeline's rule; in half the
scenes a second instance of one of the categories stands there too (the relation's case, in every second scene).
Every category in the scene is asked by name. Ground truth is used for the evaluation only
(each cluster's majority object).

Figures, per n_views (NAMING_VIEWS is chosen here):
  by_name            a category standing there once: the pipeline's pick (the best name score)
                     is it; chance: the mean of 1 / clusters over those asks
  relation@margin    a category standing there twice, each relation asked: the pipeline's pick
                     (the relation among the two best name scores and any within the margin)
                     is the object the same relation names among the ground-truth objects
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
from ovgrasp_studio.perception.segment_scene import NAME_MARGIN, pick, segment_scene  # noqa: E402

VIEWS = (1, 2, 4)
MARGINS = (0.0, 0.05, 0.1, 0.2)
RELATIONS = ("left", "right", "nearest", "largest", "smallest")


def scene_names(rng, pool: dict[str, list[str]], twin: bool) -> list[str]:
    cats = sorted(pool)
    m = int(rng.integers(2, 4 if twin else 5))        # 2-4 objects in all
    chosen = [str(c) for c in rng.choice(cats, size=m, replace=False)]
    names = [str(rng.choice(pool[c])) for c in chosen]
    if twin:
        c = chosen[0]
        names.append(str(rng.choice([n for n in pool[c] if n not in names])))
    return names


def measure(names: list[str], seed: int, scorer, text: dict) -> dict:
    obs = observe(names, seed=seed, n_points=None, depth_noise=SENSOR, scene_cloud=True)
    cloud, pose = obs.cloud, obs.camera.pose
    seg = segment_scene(cloud.points, camera_pose=pose, seed=seed, colors=cloud.colors)
    truth = []
    for k in range(len(seg.clusters)):
        ids = cloud.object_id[seg.labels == k]
        truth.append(int(np.bincount(ids[ids >= 0]).argmax()) if (ids >= 0).any() else -1)
    cats = [n.split("/")[0] for n in names]
    row = {"objects": names, "seed": seed, "clusters": len(seg.clusters), "asks": []}
    embeddings = {nv: np.stack([cluster_embedding(scorer, cloud.points[seg.labels == k], cloud.colors[seg.labels == k],
                                                  n_views=nv) for k in range(len(seg.clusters))]) for nv in VIEWS}
    for c in dict.fromkeys(cats):
        mine = [i for i, x in enumerate(cats) if x == c]
        ask = {"category": c, "count": len(mine), "picks": {}}
        for nv in VIEWS:
            scores = text[c] @ embeddings[nv].T
            if len(mine) == 1:          # by name alone: the best score is the target
                chosen, _, _ = pick(seg.clusters, None, pose, names=scores)
                ask["picks"][str(nv)] = {"none": truth[chosen] == mine[0]}
                continue
            gt = [{"points": int((cloud.object_id == i).sum()),
                   "centroid": cloud.points[cloud.object_id == i].mean(axis=0).tolist()} for i in mine]
            ask["picks"][str(nv)] = {}
            for relation in RELATIONS:
                meant = mine[pick(gt, relation, pose)[0]]
                for m in MARGINS:
                    chosen, _, _ = pick(seg.clusters, relation, pose, names=scores, margin=m)
                    ask["picks"][str(nv)][f"{relation}@{m}"] = truth[chosen] == meant
        row["asks"].append(ask)
    return row


def summarise(rows: list[dict]) -> dict:
    out = {}
    asks = [a for r in rows for a in r["asks"]]
    once = [a for a in asks if a["count"] == 1]
    twice = [a for a in asks if a["count"] > 1]
    for nv in VIEWS:
        entry = {"by_name": round(float(np.mean([a["picks"][str(nv)]["none"] for a in once])), 4), "n_once": len(once),
                 "chance": round(float(np.mean([1 / r["clusters"] for r in rows for a in r["asks"]
                                                if a["count"] == 1])), 4), "n_twice": len(twice)}
        for m in MARGINS:
            hits = [a["picks"][str(nv)][f"{rel}@{m}"] for a in twice for rel in RELATIONS]
            entry[f"relation@{m}"] = round(float(np.mean(hits)), 4) if hits else None
        out[str(nv)] = entry
    return out


def markdown(result: dict) -> str:
    lines = ["# Picking the named object (grounding/naming.py)", "",
             f"`{result['command']}` on {result['machine'].get('cpu', '?')}; {result['scenes']} scenes of the "
             f"{result['split']} split, {result['minutes']} min. Scorer: {result['scorer']}; shipped "
             f"NAMING_VIEWS / NAME_MARGIN at this commit: {result['naming_views']} / {result['name_margin']}.", "",
             "by name: the asked category stands there once, the instruction names it (the pipeline's pick: "
             "the best name score); relation@m: it stands there twice and each of "
             f"{', '.join(RELATIONS)} is asked (the relation chooses among the two best name scores and any "
             "within m of the best), against the object the same relation names among the ground-truth objects.", "",
             "| views | by name | chance | n | " + " | ".join(f"relation @{m}" for m in MARGINS) + " | n twice (x5 relations) |",
             "|---" * (4 + len(MARGINS) + 1) + "|"]
    for nv, e in result["summary"].items():
        lines.append(f"| {nv} | {e['by_name']} | {e['chance']} | {e['n_once']} | "
                     + " | ".join(str(e[f'relation@{m}']) for m in MARGINS) + f" | {e['n_twice']} |")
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
