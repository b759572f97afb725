"""Benchmark the MuJoCo grasp trial: speed (one trial, a batch of 100 on all cores) and the
calibration that decides handle grasps (how far from the centre of mass a hammer holds).

    .venv/bin/python benchmarks/bench_simulation.py [--grasps 100] [--repeats 3] [--no-sweep]

Writes benchmarks/results/simulation.json and simulation.md. Timings on a shared machine are
noisy: compare the ratios measured within one run (serial vs batch), not across runs.
"""

from __future__ import annotations

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

import argparse
import datetime as dt
import os
import platform
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from ovgrasp_studio import gripper
from ovgrasp_studio.atomic import write_json, write_text
from ovgrasp_studio.objects.collision import convex_parts
from ovgrasp_studio.objects.library import load_object
from ovgrasp_studio.simulation import REASONS, TrialParams, run_trial, run_trials
from ovgrasp_studio.simulation.batch import default_workers
from ovgrasp_studio.simulation.scene import TrialScene

RESULTS = Path(__file__).resolve().parent / "results"
OBJECTS = ("box/000", "mug/000", "hammer/000")


def surface_grasps(obj, k: int, seed: int) -> np.ndarray:
    """K grasps a naive antipodal sampler would propose: the pads close along the surface
    normal at a random surface point, the TCP 0.5-3 cm inside, the approach roughly
    towards the object's centre. A realistic mix of holds, slips and start collisions."""
    rng = np.random.default_rng(seed)
    points, normals, _ = obj.sample_surface(k, seed=seed)
    centre = obj.mesh.bounds.mean(axis=0)
    grasps = []
    for p, n in zip(points, normals):
        closing = n / np.linalg.norm(n)
        tcp = p - closing * rng.uniform(0.005, 0.03)
        towards = centre - tcp + rng.normal(scale=0.03, size=3)
        approach = towards - closing * (towards @ closing)
        if np.linalg.norm(approach) < 1e-6:
            approach = np.cross(closing, np.eye(3)[int(np.argmin(np.abs(closing)))])
        grasps.append(gripper.pose_from_tcp(tcp, approach, closing))
    return np.stack(grasps)


def time_serial(obj, grasps, params) -> tuple[float, list, list]:
    """Seconds for each trial run one after another in this process."""
    seconds, outcomes = [], []
    for g in grasps:
        t0 = time.perf_counter()
        outcomes.append(run_trial(obj, g, params=params))
        seconds.append(time.perf_counter() - t0)
    return float(np.sum(seconds)), seconds, outcomes


def bench_object(name: str, k: int, repeats: int, workers: int, params: TrialParams) -> dict:
    obj = load_object(name)
    t0 = time.perf_counter()
    hulls = convex_parts(obj)
    hull_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    TrialScene.build(obj, params, hulls)
    compile_s = time.perf_counter() - t0

    grasps = surface_grasps(obj, k, seed=0)
    run_trial(obj, grasps[0], params=params)                       # warm the scene cache
    # serial and batch runs alternate, so both see the same background load
    serial_runs, batch_s = [], []
    for _ in range(repeats):
        serial_runs.append(time_serial(obj, grasps, params))
        t0 = time.perf_counter()
        batch = run_trials(obj, grasps, workers=workers, progress=False, params=params)
        batch_s.append(time.perf_counter() - t0)
    serial_s, per_trial, outcomes = min(serial_runs, key=lambda r: r[0])
    assert [o.to_dict() for o in batch] == [o.to_dict() for o in outcomes], "batch and serial outcomes differ"

    per_trial = np.asarray(per_trial)
    full = np.array([o.reason not in ("collision_at_start",) for o in outcomes])
    counts = {r: sum(o.reason == r for o in outcomes) for r in REASONS}
    return {
        "object": name,
        "convex_parts": len(hulls),
        "hull_load_ms": round(hull_s * 1e3, 1),
        "scene_compile_ms": round(compile_s * 1e3, 1),
        "grasps": k,
        "ms_per_trial": round(serial_s / k * 1e3, 2),
        "ms_per_simulated_trial": round(float(per_trial[full].mean() * 1e3), 2) if full.any() else None,
        "ms_per_rejected_trial": round(float(per_trial[~full].mean() * 1e3), 2) if (~full).any() else None,
        "ms_serial_100": round(serial_s / k * 100 * 1e3, 1),
        "ms_per_batch_100": round(min(batch_s) / k * 100 * 1e3, 1),
        "batch_speedup": round(serial_s / min(batch_s), 2),
        "outcomes": counts,
    }


def lever_sweep(params: TrialParams) -> dict:
    """Does a top-down hammer-handle grasp hold, by distance from the centre of mass, for
    three torsional frictions and three shake strengths? (seeds 0-2 each)."""
    hammer = load_object("hammer/000")
    com_x = float(hammer.mesh.center_mass[0])
    z = hammer.meta["dims"]["head_height"] / 2
    levers = [0.03, 0.06, 0.09, 0.12, 0.14, 0.16, 0.18, 0.20]
    shakes = {"mild (1.5 cm, 0.15 rad)": (0.015, 0.15), "default (2 cm, 0.3 rad)": (0.02, 0.3), "hard (2 cm, 0.5 rad)": (0.02, 0.5)}
    rows = []
    for torsion in (0.005, 0.01, 0.03):
        for label, (amp, ang) in shakes.items():
            p = replace(params, torsional_friction=torsion, shake_amplitude=amp, shake_angle=ang)
            held = []
            for lever in levers:
                grasp = gripper.pose_from_tcp([com_x - lever, 0.0, z], [0, 0, -1], [0, 1, 0])
                held.append(sum(run_trial(hammer, grasp, seed=s, params=p).success for s in range(3)))
            rows.append({"torsional_friction": torsion, "shake": label, "held_of_3": dict(zip(map(str, levers), held))})
    return {"object": "hammer/000", "levers_m": levers, "rows": rows}


def git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def sweep_table(sweep: dict, title: str) -> list[str]:
    """The lever sweep's markdown: hammer handle grasps held (of 3 seeds) per setting and lever."""
    levers = sweep["levers_m"]
    lines = ["", f"## {title}: hammer handle grasps held (of 3 seeds) by distance from the centre of mass", "",
             "| torsional friction | shake | " + " | ".join(f"{x:.2f} m" for x in levers) + " |",
             "|---|---|" + "---|" * len(levers)]
    for row in sweep["rows"]:
        cells = " | ".join(str(row["held_of_3"][str(x)]) for x in levers)
        lines.append(f"| {row['torsional_friction']} | {row['shake']} | {cells} |")
    return lines


def markdown(result: dict) -> str:
    m = result["machine"]
    lines = [
        "# Simulation benchmark",
        "",
        f"`{result['command']}` on {m['date']} ({m['platform']}, {m['cpu_count']} cores, "
        f"mujoco {m['mujoco']}, python {m['python']}, commit {result['commit']}).",
        f"Shared, noisy machine (1-min load average {m['load_average_at_start'][0]} at the start, "
        f"{m['load_average_at_end'][0]} at the end, on {m['cpu_count']} cores): compare ratios within this run, "
        "not absolute times across runs; the batch speedup is bounded by the cores other work leaves free.",
        "",
        f"All objects: **{result['ms_per_trial']} ms per trial** (serial), "
        f"**{result['ms_per_batch_100']} ms per batch of 100** on {result['workers']} workers.",
        "",
        "| object | hulls | scene compile ms | ms / trial | ms / simulated trial | ms / rejected trial | serial 100 ms | batch 100 ms | speedup | outcomes |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["objects"]:
        outcomes = ", ".join(f"{k} {v}" for k, v in r["outcomes"].items() if v)
        lines.append(
            f"| {r['object']} | {r['convex_parts']} | {r['scene_compile_ms']} | {r['ms_per_trial']} | {r['ms_per_simulated_trial']} | "
            f"{r['ms_per_rejected_trial']} | {r['ms_serial_100']} | {r['ms_per_batch_100']} | {r['batch_speedup']}x | {outcomes} |"
        )
    sweep = result.get("calibration_sweep")
    if sweep:
        lines += sweep_table(sweep, "Calibration")
        lines += ["", "Defaults: torsional friction 0.005, shake 2 cm / 0.3 rad at 2.5 Hz (see docs/simulation.md)."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3, help="best of N for each timing")
    parser.add_argument("--workers", type=int, default=None, help="batch workers (default: every core)")
    parser.add_argument("--no-sweep", action="store_true", help="skip the calibration sweep")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)

    params = TrialParams()
    workers = args.workers or default_workers()
    per_object = [bench_object(n, args.grasps, args.repeats, workers, params) for n in OBJECTS]
    total = sum(r["grasps"] for r in per_object)
    result = {
        "command": "python benchmarks/bench_simulation.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "commit": git_commit(),
        "machine": {
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "mujoco": mujoco.__version__,
            "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "load_average_at_start": [round(x, 2) for x in os.getloadavg()],
        },
        "workers": workers,
        "params": params.to_dict(),
        "ms_per_trial": round(sum(r["ms_per_trial"] * r["grasps"] for r in per_object) / total, 2),
        "ms_per_batch_100": round(sum(r["ms_per_batch_100"] for r in per_object) / len(per_object), 1),
        "objects": per_object,
    }
    if not args.no_sweep:
        result["calibration_sweep"] = lever_sweep(params)
    result["machine"]["load_average_at_end"] = [round(x, 2) for x in os.getloadavg()]
    write_json(args.out / "simulation.json", result)
    write_text(args.out / "simulation.md", markdown(result))
    print(markdown(result))
    return result


if __name__ == "__main__":
    main()
