"""Physics check of library categories: does each instance rest on the table, and does a grasp hold?

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/check_library_containers.py \
        [--categories kettle,teapot] [--instances 0,20,40] [--contacts 4000] [--per-part 6]

Per instance, under trial protocol 2 (TrialParams()):
  settle    the object alone on the table under gravity for 1.5 s (the trial's scene, table
            and contact parameters; the hand parked 2 m above): its centre of mass's drift (m)
            and its tilt (deg, the turn of its upright axis); toppled = tilt > 10 deg (the
            trial's knocked_over limit) or drift > 2 cm
  antipodal sample_antipodal with --contacts contacts: feasible candidates per part (both
            contacts on that part; "mixed" when the two lie on different parts)
  trials    run_trial on up to --per-part candidates of each part (in the sampler's random
            order), stopping a part at its first held grasp: tried/held per part, the failure
            reasons, and the parts under the fingers of each held grasp
  held      at least one trial held (and on which part)

CoACD decompositions are cached (objects/collision.py), so a rerun is fast. Writes
benchmarks/results/library_check_containers.json after every instance (a partial run keeps
what it measured); rows of instances this run does not check are kept from the file.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, command_line, machine_info  # noqa: E402

from ovgrasp_studio.atomic import write_json  # noqa: E402
from ovgrasp_studio.datagen.antipodal import sample_antipodal  # noqa: E402
from ovgrasp_studio.objects.library import load_object  # noqa: E402
from ovgrasp_studio.simulation import TrialParams, run_trial  # noqa: E402
from ovgrasp_studio.simulation.trial import _Run, scene_for  # noqa: E402

CATEGORIES = ("kettle", "teapot", "pitcher", "pot", "saucepan", "tumbler", "wineglass", "vase", "watering_can",
              "bucket", "spray_bottle")
OUT = RESULTS / "library_check_containers.json"
SETTLE_S = 1.5
TOPPLE_TILT_DEG = 10.0
TOPPLE_DRIFT_M = 0.02


def settle(obj, params: TrialParams) -> dict:
    """The object alone on the table under gravity: drift and tilt after SETTLE_S."""
    scene = scene_for(obj, params)
    parked = np.eye(4)
    parked[:3, 3] = (0.0, 0.0, 2.0)
    run = _Run(scene, parked, np.eye(4), seed=0, record=False)
    body = scene.object_body
    com0 = run.d.xipos[body].copy()
    up0 = run.d.xmat[body].reshape(3, 3)[:, 2].copy()
    run.advance(SETTLE_S)
    com1 = run.d.xipos[body].copy()
    up1 = run.d.xmat[body].reshape(3, 3)[:, 2]
    drift = float(np.linalg.norm(com1 - com0))
    tilt = float(np.degrees(np.arccos(np.clip(up0 @ up1, -1.0, 1.0))))
    return {"drift_m": round(drift, 5), "tilt_deg": round(tilt, 3),
            "toppled": bool(tilt > TOPPLE_TILT_DEG or drift > TOPPLE_DRIFT_M)}


def check_instance(name: str, contacts: int, per_part: int, params: TrialParams) -> dict:
    t0 = time.perf_counter()
    obj = load_object(name)
    scene_for(obj, params)                       # CoACD (cached) + compile
    t_scene = time.perf_counter() - t0
    rest = settle(obj, params)

    rng = np.random.default_rng(0)
    cands = sample_antipodal(obj, contacts, rng)
    parts = list(obj.part_names)
    if len(cands):
        lab = obj.label_points(cands.contacts.reshape(-1, 3).astype(np.float64)).reshape(-1, 2)
    else:
        lab = np.zeros((0, 2), np.int64)
    owner = np.where(lab[:, 0] == lab[:, 1], lab[:, 0], -1)
    per_part_count = {p: int((owner == k).sum()) for k, p in enumerate(parts)}
    per_part_count["mixed"] = int((owner == -1).sum())

    trials: dict[str, dict] = {}
    held_on = []
    t_trials = time.perf_counter()
    for k, part in enumerate(parts):
        idx = np.flatnonzero(owner == k)
        reasons: Counter = Counter()
        tried = held = 0
        for i in rng.permutation(idx)[:per_part]:
            outcome = run_trial(obj, cands.poses[i].astype(np.float64), seed=int(i), params=params)
            tried += 1
            reasons[outcome.reason] += 1
            if outcome.success:
                held += 1
                held_on.append({"candidate_part": part, "finger_parts": list(outcome.finger_parts),
                                "drift_m": outcome.drift_m, "rotation_deg": outcome.rotation_deg})
                break
        trials[part] = {"tried": tried, "held": held, "reasons": dict(reasons)}
    return {
        "name": name, "mass_kg": round(obj.mass, 4), "friction": obj.friction,
        "extents_m": [round(float(e), 4) for e in obj.mesh.extents],
        "settle": rest,
        "antipodal": {"contacts": contacts, "stats": cands.stats, "feasible_per_part": per_part_count},
        "trials": trials, "per_part": per_part,
        "held": bool(held_on), "held_on": held_on,
        "timing_s": {"scene": round(t_scene, 2), "trials": round(time.perf_counter() - t_trials, 2),
                     "total": round(time.perf_counter() - t0, 2)},
    }


def summary(rows: list[dict]) -> dict:
    out: dict[str, dict] = {}
    for row in rows:
        cat = row["name"].split("/")[0]
        s = out.setdefault(cat, {"instances": 0, "toppled": 0, "held": 0, "max_tilt_deg": 0.0, "max_drift_m": 0.0,
                                 "parts_with_feasible": {}, "parts_held": {}})
        s["instances"] += 1
        s["toppled"] += int(row["settle"]["toppled"])
        s["held"] += int(row["held"])
        s["max_tilt_deg"] = max(s["max_tilt_deg"], row["settle"]["tilt_deg"])
        s["max_drift_m"] = max(s["max_drift_m"], row["settle"]["drift_m"])
        for part, n in row["antipodal"]["feasible_per_part"].items():
            if part != "mixed":
                s["parts_with_feasible"][part] = s["parts_with_feasible"].get(part, 0) + int(n > 0)
        for part, t in row["trials"].items():
            s["parts_held"][part] = s["parts_held"].get(part, 0) + int(t["held"] > 0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--categories", default=",".join(CATEGORIES))
    ap.add_argument("--instances", default="0,20,40")
    ap.add_argument("--contacts", type=int, default=4000)
    ap.add_argument("--per-part", type=int, default=6)
    args = ap.parse_args()
    params = TrialParams()
    names = [f"{c}/{int(i):03d}" for c in args.categories.split(",") for i in args.instances.split(",")]
    import json

    kept = json.loads(OUT.read_text())["instances"] if OUT.exists() else []
    rows = [r for r in kept if r["name"] not in names]
    order = {c: k for k, c in enumerate(CATEGORIES)}

    def key(row):
        cat, index = row["name"].split("/")
        return order.get(cat, len(order)), cat, int(index)

    started = time.time()
    for name in names:
        row = check_instance(name, args.contacts, args.per_part, params)
        rows = sorted([r for r in rows if r["name"] != name] + [row], key=key)
        print(f"{name}: toppled={row['settle']['toppled']} tilt={row['settle']['tilt_deg']:.2f} "
              f"drift={row['settle']['drift_m'] * 1000:.1f}mm held={row['held']} "
              f"feasible={row['antipodal']['feasible_per_part']} "
              f"trials={ {p: (t['held'], t['tried']) for p, t in row['trials'].items()} } ({row['timing_s']['total']} s)",
              flush=True)
        write_json(OUT, {"command": command_line(), "machine": machine_info(), "protocol": params.protocol,
                         "settle_s": SETTLE_S, "topple_if": {"tilt_deg": TOPPLE_TILT_DEG, "drift_m": TOPPLE_DRIFT_M},
                         "contacts": args.contacts,
                         "wall_s": round(time.time() - started, 1), "summary": summary(rows), "instances": rows})


if __name__ == "__main__":
    main()
