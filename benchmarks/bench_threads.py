"""Every stage idle and with one core kept busy, old thread policy vs new, side by side in one run.

    .venv/bin/python benchmarks/bench_threads.py [--repeats 3] [--rounds 2]

The thread policy (ovgrasp_studio/threads.py) must be in place before libgomp starts, so each
(policy, load) cell runs in a fresh worker process of this script: ``old`` is the libraries'
own defaults (``OVGRASP_THREAD_POLICY=off``, no ``OMP_WAIT_POLICY``), ``new`` the package's
policy, ``threads=1`` the new policy at one torch thread (the alternative the policy was chosen
against). "Busy" is a helper process spinning on one core, which this script starts before the
worker and kills after it. Cells are run in rounds, in a different order each round, so drift in
the machine's speed hits every cell alike; a stage's figure is the median over rounds of each
round's median.

A worker loads the models with one warm-up run, then times ``--repeats`` runs of the real
pipeline (run_pipeline, every stage, MuJoCo included) on mug/003 and two generator training
steps (forward and backward at the default batch: 16 clouds × 32 grasps) on the shipped
weights. Writes benchmarks/results/threads.json and threads.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ovgrasp_studio  # noqa: F401  (the thread policy, before anything imports torch)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, command_line, machine_info, merge_json  # noqa: E402

from ovgrasp_studio.atomic import write_json, write_text  # noqa: E402

CASE = ("mug/003", "grasp the mug by its handle")
STAGES = ("observe", "render", "segment", "score", "fuse", "encode", "generate", "assess", "contacts", "rank",
          "simulate", "train_step")
POLICIES = {
    "old": {"OVGRASP_THREAD_POLICY": "off"},
    "new": {},
    "threads=1": {"OMP_NUM_THREADS": "1"},
}
TARGET_RATIO = 1.5


# --- the worker: one (policy, load) cell, in its own process ----------------------------------
def _train_step_ms(steps: int = 2) -> float:
    import numpy as np
    import torch

    from ovgrasp_studio.generation.checkpoint import load_generator
    from ovgrasp_studio.generation.diffusion import diffusion_loss

    model = load_generator().train()
    rng = np.random.default_rng(0)
    n = model.config.num_points
    clouds = torch.from_numpy(rng.normal(0, 0.3, (16, n, 3)).astype(np.float32))
    poses = torch.eye(4).repeat(16, 32, 1, 1)
    poses[..., :3, 3] = torch.from_numpy(rng.normal(0, 0.3, (16, 32, 3)).astype(np.float32))
    opt = torch.optim.AdamW(model.parameters(), lr=1e-6)
    times = []
    for s in range(steps + 1):                                   # the first step warms up
        t = time.perf_counter()
        loss, _ = diffusion_loss(model, clouds, poses, torch.Generator().manual_seed(s))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times[1:])


def worker(repeats: int) -> dict:
    import torch

    from ovgrasp_studio import threads
    from ovgrasp_studio.pipeline.models import ModelRegistry
    from ovgrasp_studio.pipeline.params import PipelineParams
    from ovgrasp_studio.pipeline.run import run_pipeline
    from ovgrasp_studio.pipeline.source import Source
    from ovgrasp_studio.pipeline.stages import TIMING_STAGE

    models = ModelRegistry()
    runs = []
    with tempfile.TemporaryDirectory(prefix="ovgrasp-threads-") as store:
        run_pipeline(Source.library(CASE[0]), CASE[1], PipelineParams(), store_root=store, progress=False,
                     models=models)                                          # warm-up: loads every model
        for r in range(repeats):
            result = run_pipeline(Source.library(CASE[0]), CASE[1], PipelineParams(seed=r), store_root=store,
                                  progress=False, models=models)
            timings = json.loads((Path(result["path"]) / "session.json").read_text())["last_run"]["timings_ms"]
            runs.append({k: float(timings[TIMING_STAGE.get(k, k)]) for k in STAGES if k != "train_step"})
    stage_ms = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    stage_ms["train_step"] = _train_step_ms()
    return {"stage_ms": stage_ms, "policy": dict(threads.state), "torch_threads": torch.get_num_threads(),
            "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY")}


# --- the driver ---------------------------------------------------------------------------
def _spinner() -> subprocess.Popen:
    """A process that keeps one core busy until it is killed (no torch, no OpenMP)."""
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def run_cell(policy: str, busy: bool, repeats: int) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_WAIT_POLICY", "OMP_NUM_THREADS", "OVGRASP_THREAD_POLICY")}
    env |= POLICIES[policy]
    spinner = _spinner() if busy else None
    try:
        if spinner is not None:
            time.sleep(0.5)                                       # let it take its core
        out = subprocess.run([sys.executable, __file__, "--worker", "--repeats", str(repeats)], env=env,
                             capture_output=True, text=True, timeout=1800)
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()
    if out.returncode != 0:
        raise RuntimeError(f"worker {policy}/{'busy' if busy else 'idle'} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3, help="timed pipeline runs per cell")
    ap.add_argument("--rounds", type=int, default=2, help="times every cell is run, in a rotated order")
    ap.add_argument("--policies", default=",".join(POLICIES), help="comma-separated subset of " + ", ".join(POLICIES))
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(args.repeats)))
        return
    policies = [p for p in args.policies.split(",") if p]
    cells = [(p, busy) for p in policies for busy in (False, True)]
    per_round: dict[tuple, list[dict]] = {c: [] for c in cells}
    meta: dict[tuple, dict] = {}
    started = time.perf_counter()
    for r in range(args.rounds):
        order = cells[r % len(cells):] + cells[:r % len(cells)]
        for policy, busy in order:
            res = run_cell(policy, busy, args.repeats)
            per_round[(policy, busy)].append(res["stage_ms"])
            meta[(policy, busy)] = {k: res[k] for k in ("policy", "torch_threads", "omp_wait_policy")}
            print(f"round {r + 1} {policy:>9} {'busy' if busy else 'idle'}: "
                  + ", ".join(f"{k} {v:.0f}" for k, v in res["stage_ms"].items()), flush=True)
    table: dict[str, dict] = {}
    for policy in policies:
        idle = {k: round(statistics.median(x[k] for x in per_round[(policy, False)]), 1) for k in STAGES}
        busy = {k: round(statistics.median(x[k] for x in per_round[(policy, True)]), 1) for k in STAGES}
        ratio = {k: round(busy[k] / idle[k], 2) if idle[k] > 0 else None for k in STAGES}
        worst = max((k for k in STAGES if ratio[k] is not None), key=lambda k: ratio[k])
        table[policy] = {"idle_ms": idle, "busy_ms": busy, "busy_vs_idle": ratio,
                         "busy_vs_idle_max_ratio": ratio[worst], "worst_stage": worst,
                         "worker": meta[(policy, False)]}
    results = {
        "policies": table,
        "busy_vs_idle_max_ratio": table.get("new", {}).get("busy_vs_idle_max_ratio"),
        "busy_vs_idle_max_ratio_old": table.get("old", {}).get("busy_vs_idle_max_ratio"),
        "target_ratio": TARGET_RATIO, "case": list(CASE), "repeats": args.repeats, "rounds": args.rounds,
        "minutes": round((time.perf_counter() - started) / 60, 1),
        "command": command_line(), "machine": machine_info(),
    }
    write_json(RESULTS / "threads.json", results)
    new, old = table.get("new"), table.get("old")
    merge_json(RESULTS / "latency.json", {   # the keys beside bench_latency's, from this run
        "busy_vs_idle_max_ratio": results["busy_vs_idle_max_ratio"],
        "busy_vs_idle_max_ratio_old": results["busy_vs_idle_max_ratio_old"],
        "stage_ms_idle_busy": {"new": new and {"idle": new["idle_ms"], "busy": new["busy_ms"]},
                               "old": old and {"idle": old["idle_ms"], "busy": old["busy_ms"]}},
        "threads_command": results["command"]})
    write_text(RESULTS / "threads.md", markdown(results))
    print(markdown(results))


def markdown(r: dict) -> str:
    m = r["machine"]
    pol = r["policies"]
    lines = [
        "# Thread policy: every stage idle and with one core busy",
        "",
        f"`{r['command']}` on {m['cpu']} ({m['cpu_count']} cores), {m['date']}; {r['case'][0]} "
        f"\"{r['case'][1]}\", median of {r['repeats']} runs per cell and of {r['rounds']} rounds "
        f"({r['minutes']} min). Busy = one process spinning on one core, started and killed by the script.",
        "",
        "| stage | " + " | ".join(f"{p} idle | {p} busy | ratio" for p in pol) + " |",
        "|---|" + "---|---|---|" * len(pol),
    ]
    for k in STAGES:
        cells = []
        for p in pol.values():
            cells += [f"{p['idle_ms'][k]:.0f}", f"{p['busy_ms'][k]:.0f}", f"{p['busy_vs_idle'][k]:.2f}×"]
        lines.append(f"| {k} (ms) | " + " | ".join(cells) + " |")
    lines += [""] + [f"- **{name}**: worst stage {p['worst_stage']} at {p['busy_vs_idle_max_ratio']:.2f}× its idle "
                     f"time (target ≤ {r['target_ratio']}×); torch threads {p['worker']['torch_threads']}, "
                     f"OMP_WAIT_POLICY {p['worker']['omp_wait_policy'] or 'unset'}." for name, p in pol.items()]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
