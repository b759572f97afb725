"""Trial protocol 1 vs 2 (issue 16, item 4), side by side in one run:

* per-trial time of both protocols on the same grasps, interleaved grasp by grasp (so both
  see the same background load): naive surface grasps on box/mug/hammer (as
  bench_simulation.py) and the verified positives below;
* how many grasps verified by protocol 1 (data/grasps positives, replayed with their own
  trial seeds) protocol 2 still holds, by failure reason and category, and with execution
  noise (+-5 mm, +-5 deg) on top;
* the calibration sweep of docs/simulation.md (hammer handle grasps by lever, three torsional
  frictions x three shakes) under protocol 2.

    .venv/bin/python benchmarks/bench_trial_protocol.py [--per-category 40] [--instances 000]
        [--timing-grasps 60] [--no-sweep]

Writes benchmarks/results/trial_protocol.json and trial_protocol.md. One process, one thread:
timings on a shared machine are noisy, compare the v1/v2 ratio within the run.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import datetime as dt
import os
import platform
import sys
import time
from collections import Counter
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_simulation import OBJECTS, git_commit, lever_sweep, surface_grasps, sweep_table  # noqa: E402

from ovgrasp_studio.atomic import write_json, write_text  # noqa: E402
from ovgrasp_studio.datagen.dataset import read_instance  # noqa: E402
from ovgrasp_studio.objects.library import load_object  # noqa: E402
from ovgrasp_studio.simulation import REASONS, TrialParams, run_trial  # noqa: E402
from ovgrasp_studio.simulation.params import TRIAL_PROTOCOL  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
ROOT = Path(__file__).resolve().parents[1]
CATEGORIES = ("bottle", "bowl", "box", "hammer", "knife", "mug", "pan", "scissors", "spatula", "tshape")
V1, V2 = TrialParams.v1(), TrialParams()
NOISY = TrialParams(noise_m=0.005, noise_deg=5.0)


def timed(obj, grasp, seed, params):
    t0 = time.perf_counter()
    outcome = run_trial(obj, grasp, seed=int(seed), params=params)
    return outcome, time.perf_counter() - t0


def timing(k: int, repeats: int) -> list[dict]:
    """Both protocols on the same naive surface grasps, interleaved; each grasp's best of the repeats."""
    rows = []
    for name in OBJECTS:
        obj = load_object(name)
        grasps = surface_grasps(obj, k, seed=0)
        for p in (V1, V2):
            run_trial(obj, grasps[0], params=p)                      # compile both scenes first
        secs = {1: np.full((repeats, k), np.inf), 2: np.full((repeats, k), np.inf)}
        outs = {1: [None] * k, 2: [None] * k}
        for r in range(repeats):
            for i, g in enumerate(grasps):                           # interleaved: same load for both
                for p in (V1, V2):
                    o, t = timed(obj, g, 0, p)
                    secs[p.protocol][r, i] = t
                    outs[p.protocol][i] = o
        row = {"object": name, "grasps": k}
        for v in (1, 2):
            best = secs[v].min(axis=0)
            full = np.array([o.reason != "collision_at_start" for o in outs[v]])
            row[f"v{v}"] = {
                "ms_per_trial": round(float(best.mean() * 1e3), 2),
                "ms_per_simulated_trial": round(float(best[full].mean() * 1e3), 2) if full.any() else None,
                "ms_median_simulated_trial": round(float(np.median(best[full]) * 1e3), 2) if full.any() else None,
                "ms_per_rejected_trial": round(float(best[~full].mean() * 1e3), 2) if (~full).any() else None,
                "outcomes": {r: c for r, c in Counter(o.reason for o in outs[v]).items()},
            }
        rows.append(row)
    return rows


def positives(category: str, instance: str, n: int, rng) -> tuple:
    data = read_instance(ROOT / "data" / "grasps", "train", f"{category}/{instance}")
    rows = np.flatnonzero(data.label == 1)
    pick = np.sort(rng.choice(rows, size=min(n, len(rows)), replace=False))
    return data.poses[pick].astype(np.float64), data.trial_seed[pick], data.kind[pick]


def compare(categories, instances, n: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    per_cat, examples = {}, []
    secs = {"v1": [], "v2": []}
    for cat in categories:
        counts = {"v1": Counter(), "v2": Counter(), "v2_noise": Counter()}
        turned, n_cat, v1_rot, why = [], 0, [], Counter()
        for inst in instances:
            name = f"{cat}/{inst}"
            obj = load_object(name)
            poses, seeds, _ = positives(cat, inst, n, rng)
            for p in (V1, V2, NOISY):
                run_trial(obj, poses[0], seed=int(seeds[0]), params=p)   # hulls and scenes before timing
            for pose, s in zip(poses, seeds):
                o1, t1 = timed(obj, pose, s, V1)
                o2, t2 = timed(obj, pose, s, V2)
                o3 = run_trial(obj, pose, seed=int(s), params=NOISY)
                secs["v1"].append(t1)
                secs["v2"].append(t2)
                counts["v1"][o1.reason] += 1
                counts["v2"][o2.reason] += 1
                counts["v2_noise"][o3.reason] += 1
                v1_rot.append(o1.rotation_deg)
                if o1.success and o2.success:
                    turned.append(o2.rotation_deg)
                if o2.reason in ("slipped_during_lift", "dropped_in_shake"):
                    why["lost contact" if "lost contact" in o2.detail else "turned" if "turned" in o2.detail else "moved"] += 1
                if o1.success and not o2.success and len(examples) < 40:
                    examples.append({"object": name, "seed": int(s), "reason": o2.reason, "detail": o2.detail})
                n_cat += 1
        per_cat[cat] = {
            "positives": n_cat,
            **{k: {r: c[r] for r in REASONS if c[r]} for k, c in counts.items()},
            "v1_successes_turning_over_10_deg": int(sum(r > 10 for r in v1_rot)),
            "v2_slips_by_kind": dict(why),
            "v2_held_rotation_deg_p90": round(float(np.percentile(turned, 90)), 2) if turned else None,
        }
    total = {k: Counter() for k in ("v1", "v2", "v2_noise")}
    for row in per_cat.values():
        for k in total:
            total[k].update(row[k])
    n_all = sum(r["positives"] for r in per_cat.values())
    return {
        "positives": n_all,
        "held_share": {k: round(c["success"] / n_all, 4) if n_all else None for k, c in total.items()},
        "reasons": {k: {r: c[r] for r in REASONS if c[r]} for k, c in total.items()},
        "per_category": per_cat,
        "ms_per_trial_on_positives": {k: round(float(np.mean(v) * 1e3), 2) for k, v in secs.items()},
        "ms_median_trial_on_positives": {k: round(float(np.median(v) * 1e3), 2) for k, v in secs.items()},
        "v2_slips_by_kind": dict(sum((Counter(r["v2_slips_by_kind"]) for r in per_cat.values()), Counter())),
        "failure_examples": examples,
    }


def markdown(result: dict) -> str:
    m = result["machine"]
    lines = [
        "# Trial protocol 1 vs 2",
        "",
        f"`{result['command']}` on {m['date']} ({m['platform']}, {m['cpu_count']} cores, mujoco {m['mujoco']}, "
        f"commit {result['commit']}; 1-min load {m['load_average_at_start'][0]} at the start, "
        f"{m['load_average_at_end'][0]} at the end). One process, one thread; v1 and v2 interleaved grasp by grasp.",
        "",
        "## Per-trial time (ms, best of the repeats)",
        "",
        "Naive surface grasps (bench_simulation.py's sampler); each grasp's best of the repeats. The table makes",
        "more of them start collisions under v2, so compare the simulated columns.",
        "",
        "| object | grasps | v1 ms / trial | v2 ms / trial | v1 simulated (mean / median) | v2 simulated (mean / median) | v1 rejected | v2 rejected | v1 outcomes | v2 outcomes |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["timing"]:
        a, b = r["v1"], r["v2"]
        fmt = lambda o: ", ".join(f"{k} {v}" for k, v in sorted(o.items()))  # noqa: E731
        lines.append(f"| {r['object']} | {r['grasps']} | {a['ms_per_trial']} | {b['ms_per_trial']} | "
                     f"{a['ms_per_simulated_trial']} / {a['ms_median_simulated_trial']} | "
                     f"{b['ms_per_simulated_trial']} / {b['ms_median_simulated_trial']} | {a['ms_per_rejected_trial']} | "
                     f"{b['ms_per_rejected_trial']} | {fmt(a['outcomes'])} | {fmt(b['outcomes'])} |")
    c = result["comparison"]
    t, tm = c["ms_per_trial_on_positives"], c["ms_median_trial_on_positives"]
    lines += [
        "",
        f"On the {c['positives']} verified positives below (interleaved, one run each): v1 {t['v1']} ms mean / "
        f"{tm['v1']} ms median, v2 {t['v2']} ms mean / {tm['v2']} ms median per trial.",
        "",
        "## Verified positives (data/grasps, protocol 1) replayed with their own seeds",
        "",
        f"Held: v1 **{c['held_share']['v1']:.1%}**, v2 **{c['held_share']['v2']:.1%}**, "
        f"v2 with execution noise (+-5 mm, +-5 deg) **{c['held_share']['v2_noise']:.1%}** of {c['positives']}.",
        "",
        "| category | positives | v1 held | v2 held | v2 noise held | " + " | ".join(f"v2 {r}" for r in REASONS[1:]) +
        " | v1 held but turned > 10 deg | v2 held: rotation p90 (deg) |",
        "|---|---|---|---|---|" + "---|" * (len(REASONS) - 1) + "---|---|",
    ]
    rows = list(c["per_category"].items()) + [("all", {"positives": c["positives"], **c["reasons"],
                                                        "v1_successes_turning_over_10_deg": sum(
                                                            r["v1_successes_turning_over_10_deg"] for r in c["per_category"].values()),
                                                        "v2_held_rotation_deg_p90": ""})]
    for cat, r in rows:
        cells = " | ".join(str(r["v2"].get(x, 0)) for x in REASONS[1:])
        lines.append(f"| {cat} | {r['positives']} | {r['v1'].get('success', 0)} | {r['v2'].get('success', 0)} | "
                     f"{r['v2_noise'].get('success', 0)} | {cells} | {r['v1_successes_turning_over_10_deg']} | "
                     f"{r['v2_held_rotation_deg_p90']} |")
    lines += ["", "v2 with noise, by reason: " + ", ".join(f"{k} {v}" for k, v in c["reasons"]["v2_noise"].items()),
              "", "v2 slips (slipped_during_lift + dropped_in_shake) by what failed first: " +
              ", ".join(f"{k} {v}" for k, v in c["v2_slips_by_kind"].items()), ""]
    if c["failure_examples"]:
        lines += ["Examples of v1 positives that v2 fails:", ""]
        lines += [f"* {e['object']} seed {e['seed']}: {e['reason']}: {e['detail']}" for e in c["failure_examples"][:15]]
    sweep = result.get("calibration_sweep")
    if sweep:
        lines += sweep_table(sweep, "Calibration sweep under protocol 2")
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-category", type=int, default=40, help="positives drawn per instance")
    parser.add_argument("--categories", nargs="+", default=list(CATEGORIES))
    parser.add_argument("--instances", nargs="+", default=["000"], help="train instances per category")
    parser.add_argument("--timing-grasps", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-sweep", action="store_true")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)

    result = {
        "command": "python benchmarks/bench_trial_protocol.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "commit": git_commit(),
        "trial_protocol_version": TRIAL_PROTOCOL,
        "machine": {
            "cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "mujoco": mujoco.__version__, "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "load_average_at_start": [round(x, 2) for x in os.getloadavg()],
        },
        "params": {"v1": V1.to_dict(), "v2": V2.to_dict(), "v2_noise": {"noise_m": NOISY.noise_m, "noise_deg": NOISY.noise_deg}},
    }
    result["comparison"] = compare(args.categories, args.instances, args.per_category, args.seed)
    result["timing"] = timing(args.timing_grasps, args.repeats)
    if not args.no_sweep:
        result["calibration_sweep"] = lever_sweep(V2)
    result["machine"]["load_average_at_end"] = [round(x, 2) for x in os.getloadavg()]
    write_json(args.out / "trial_protocol.json", result)
    write_text(args.out / "trial_protocol.md", markdown(result))
    print(markdown(result))
    return result


if __name__ == "__main__":
    main()
