"""Physics check of procedural categories: does each instance rest still, and can a Panda hold it?

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/check_library_tools.py [--categories a,b] [--instances 0,20,40]

Per instance, under trial protocol 2 (the default TrialParams):
  settle   the object is put on the table (as every trial starts) with the hand 1 m away and
           simulated under gravity for ``--settle-s`` seconds: drift of its centre of mass (mm),
           tilt of its up axis and total rotation (deg). Toppled: tilt > 10 deg (the trial's
           knocked_over limit) or drift > 20 mm.
  pairs    antipodal contact pairs from ``--contacts`` sampled contacts and the feasible hand
           poses around them (datagen/antipodal.py, the dataset's sampler), per part: a pair
           counts for a part when both contacts lie on it, else under "mixed".
  coacd    the decomposition runs in a child process (objects/collision.py: CoACD can abort its
           process): a failure is recorded as coacd_failed and the instance skipped.
  trials   per part, up to ``--trials-per-part`` of its feasible candidates (seeded order) run as
           trials until one holds: held yes/no per part, which parts held, the first success.
The first run decomposes each instance with CoACD (~2-30 s, cached on disk).
Writes benchmarks/results/library_check_tools.json. ``--sheet docs/img/library_tools.png`` instead
writes the part-coloured contact sheet of instance 0 of each category.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, command_line, machine_info  # noqa: E402

from ovgrasp_studio.atomic import write_json  # noqa: E402
from ovgrasp_studio.errors import OvgraspError  # noqa: E402
from ovgrasp_studio.datagen.antipodal import AntipodalConfig, contact_pairs, sample_antipodal  # noqa: E402
from ovgrasp_studio.objects.library import load_object  # noqa: E402
from ovgrasp_studio.simulation import TrialParams, run_trial  # noqa: E402
from ovgrasp_studio.simulation.trial import _Run, scene_for  # noqa: E402

TOOLS = ("screwdriver", "wrench", "spoon", "fork", "ladle", "toothbrush", "paintbrush", "flashlight", "dumbbell",
         "rolling_pin", "axe")
OUT = RESULTS / "library_check_tools.json"
TOPPLE_TILT_DEG = 10.0
TOPPLE_DRIFT_M = 0.02


def settle(obj, params: TrialParams, seconds: float) -> dict:
    """Rest the object on the table with the hand far away; how far does it move?"""
    scene = scene_for(obj, params)
    away = np.eye(4)
    away[:3, 3] = (0.0, 0.0, 1.0)
    run = _Run(scene, away, np.eye(4), seed=0, record=False)
    body = scene.object_body
    com0 = run.d.xipos[body].copy()
    rot0 = run.d.xmat[body].reshape(3, 3).copy()
    run.advance(seconds)
    rot = run.d.xmat[body].reshape(3, 3) @ rot0.T
    drift = float(np.linalg.norm(run.d.xipos[body] - com0))
    tilt = float(np.degrees(np.arccos(np.clip(rot[2, 2], -1.0, 1.0))))
    turn = float(np.degrees(np.arccos(np.clip((np.trace(rot) - 1) / 2, -1.0, 1.0))))
    return {"drift_mm": round(1000 * drift, 2), "tilt_deg": round(tilt, 2), "rotation_deg": round(turn, 2),
            "toppled": bool(tilt > TOPPLE_TILT_DEG or drift > TOPPLE_DRIFT_M),
            "diverged": bool(run.d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)}


def pair_parts(obj, contacts: np.ndarray) -> list[str]:
    """The part of each candidate (both contacts on one part) or "mixed"."""
    if len(contacts) == 0:
        return []
    ids = obj.label_points(contacts.reshape(-1, 3)).reshape(-1, 2)
    return [obj.part_names[a] if a == b else "mixed" for a, b in ids]


def check_instance(name: str, args, params: TrialParams) -> dict:
    t0 = time.perf_counter()
    obj = load_object(name)
    try:
        scene_for(obj, params)                      # CoACD (in a child process, objects/collision.py) + compile
    except OvgraspError as exc:                     # CoACD crashed, also without preprocessing
        return {"name": name, "coacd_failed": exc.message, "held": False, "held_parts": [],
                "settle": {"drift_mm": None, "tilt_deg": None, "toppled": None}, "parts": {}, "seconds": {"total": 0}}
    t_scene = time.perf_counter() - t0
    rest = settle(obj, params, args.settle_s)
    rng = np.random.default_rng(args.seed)
    config = AntipodalConfig()
    cands = sample_antipodal(obj, args.contacts, rng, config)
    # raw pairs per part (before the hand's table/collision filters), from the same sampler stage
    p1, p2 = contact_pairs(obj, args.contacts, np.random.default_rng(args.seed + 1), config)
    raw = pair_parts(obj, np.stack([p1, p2], axis=1)) if len(p1) else []
    feas = pair_parts(obj, cands.contacts)
    parts = list(obj.part_names)
    per_part = {p: {"pairs": raw.count(p), "feasible": feas.count(p)} for p in parts}
    per_part["mixed"] = {"pairs": raw.count("mixed"), "feasible": feas.count("mixed")}
    order = rng.permutation(len(cands))
    t1 = time.perf_counter()
    first = None
    for part in parts:
        mine = [int(i) for i in order if feas[i] == part][: args.trials_per_part]
        reasons = []
        for i in mine:
            out = run_trial(obj, cands.poses[i], seed=int(i), params=params)
            reasons.append(out.reason)
            if out.success:
                if first is None:
                    first = {"part": part, "candidate": i, "detail": out.detail, "finger_parts": list(out.finger_parts)}
                break
        per_part[part].update(trials=len(reasons), held=bool(reasons and reasons[-1] == "success"),
                              reasons={r: reasons.count(r) for r in sorted(set(reasons))})
    held_parts = [p for p in parts if per_part[p]["held"]]
    return {
        "name": name, "mass_kg": round(float(obj.mass), 4), "extents_cm": [round(100 * float(e), 1) for e in obj.mesh.extents],
        "settle": rest, "parts": per_part, "held": bool(held_parts), "held_parts": held_parts, "first_success": first,
        "sampler": cands.stats, "seconds": {"scene": round(t_scene, 1), "trials": round(time.perf_counter() - t1, 1),
                                             "total": round(time.perf_counter() - t0, 1)},
    }


def contact_sheet(categories, path: Path, index: int = 0, per_row: int = 4) -> Path:
    """Instance ``index`` of each category rendered with its parts coloured (objects.render, as
    ``ovgrasp-studio objects show``), 4 per row, the name under each."""
    from PIL import Image, ImageDraw

    from ovgrasp_studio.objects.render import render_parts

    tiles = [(f"{c}/{index:03d}", Image.fromarray(render_parts(load_object(f"{c}/{index:03d}")))) for c in categories]
    w, h = tiles[0][1].size
    rows = (len(tiles) + per_row - 1) // per_row
    sheet = Image.new("RGB", (per_row * w, rows * (h + 28)), "white")
    draw = ImageDraw.Draw(sheet)
    for k, (name, tile) in enumerate(tiles):
        x, y = (k % per_row) * w, (k // per_row) * (h + 28)
        sheet.paste(tile, (x, y))
        draw.text((x + w // 2 - 3 * len(name), y + h + 8), name, fill="black")
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--categories", default=",".join(TOOLS))
    ap.add_argument("--instances", default="0,20,40")
    ap.add_argument("--contacts", type=int, default=3000)
    ap.add_argument("--trials-per-part", type=int, default=12)
    ap.add_argument("--settle-s", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--sheet", type=Path, default=None, help="only write a contact sheet of instance 0 (PNG) and stop")
    args = ap.parse_args(argv)
    params = TrialParams()
    cats = [c for c in args.categories.split(",") if c]
    if args.sheet is not None:
        print(contact_sheet(cats, args.sheet))
        return 0
    indices = [int(i) for i in args.instances.split(",")]
    rows = []
    for cat in cats:
        for i in indices:
            row = check_instance(f"{cat}/{i:03d}", args, params)
            rows.append(row)
            s = row["settle"]
            if "coacd_failed" in row:
                print(f"{row['name']:18s} CoACD failed ({row['coacd_failed']})", flush=True)
                continue
            print(f"{row['name']:18s} settle drift {s['drift_mm']:6.2f} mm tilt {s['tilt_deg']:5.2f} deg"
                  f"{' TOPPLED' if s['toppled'] else ''} | held {row['held_parts'] or 'none'} | "
                  + " ".join(f"{p}:{v['pairs']}/{v['feasible']}" for p, v in row["parts"].items())
                  + f" | {row['seconds']['total']} s", flush=True)
            write_json(args.out, {"command": command_line(), "machine": machine_info(), "protocol": params.protocol,
                                  "topple_limits": {"tilt_deg": TOPPLE_TILT_DEG, "drift_mm": 1000 * TOPPLE_DRIFT_M},
                                  "contacts": args.contacts, "trials_per_part": args.trials_per_part,
                                  "settle_s": args.settle_s, "instances": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
