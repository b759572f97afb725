"""Generator training step time, before (the original one-shot encoder ops) and after, side by side.

Two trainings from the same seed, the same initial weights and the same batches run in
lockstep on one machine: step i of one, then step i of the other (alternating which goes
first), so a busy neighbour slows both alike. They differ only in
``PointNet2Encoder.use_reference_ops``, so the loss curves must agree up to float summation
order. Also timed on one fixed batch: farthest-point sampling and the ball query of the first
level (old and new), and, with ``--compile-check``, whether ``torch.compile`` speeds up the
first level's MLP + pooling on this CPU.

    OMP_WAIT_POLICY=PASSIVE .venv/bin/python benchmarks/bench_training_speed.py --steps 200

Writes benchmarks/results/training_speed.json and training_speed.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")   # before torch loads libgomp (docs/generation.md)

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, command_line, machine_info  # noqa: E402

# pan/000's library mesh hashes differently here than when its labels were made (the reader
# refuses such views), so the default leaves pan out: a speed benchmark needs no particular object.
DEFAULT_CATEGORIES = ("bottle", "bowl", "box", "hammer", "knife", "mug", "scissors", "spatula", "tshape")


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="data/grasps")
    ap.add_argument("--categories", nargs="+", default=list(DEFAULT_CATEGORIES))
    ap.add_argument("--steps", type=int, default=200, help="lockstep training steps of each path")
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--grasps-per-cloud", type=int, default=32)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--warmup", type=int, default=100)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1: no fight with other processes)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-warmup", type=int, default=5, help="steps left out of the timing summary")
    ap.add_argument("--compile-check", action="store_true", help="also time torch.compile on the first level's MLP")
    ap.add_argument("--out", default=str(RESULTS / "training_speed.json"))
    return ap.parse_args(argv)


def _window_means(loss: np.ndarray, width: int = 100) -> dict[str, float]:
    out = {f"{a}-{min(a + width, len(loss))}": float(loss[a : a + width].mean()) for a in range(0, len(loss), width)}
    return {k: round(v, 4) for k, v in out.items()}


def _timed(fn, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def op_timings(model, clouds) -> dict:
    """First-level FPS and ball query on one batch (seconds, median of 3)."""
    from ovgrasp_studio.generation import pointnet2 as pn

    sa1 = model.encoder.sa1
    centres = pn.gather_points(clouds, pn.farthest_point_sample(clouds, sa1.num_centres))
    dense = pn.ball_query_dense(clouds, centres, sa1.radius, sa1.max_samples)
    blocked = pn.ball_query(clouds, centres, sa1.radius, sa1.max_samples)
    return {"fps_level1_s": _timed(lambda: pn.farthest_point_sample(clouds, sa1.num_centres)),
            "ball_query_level1_before_s": _timed(lambda: pn.ball_query_dense(clouds, centres, sa1.radius, sa1.max_samples)),
            "ball_query_level1_after_s": _timed(lambda: pn.ball_query(clouds, centres, sa1.radius, sa1.max_samples)),
            "ball_query_indices_identical": bool((dense == blocked).all())}


def compile_check(model, clouds) -> dict:
    """Forward + backward of the first level's MLP + max-pool, eager vs torch.compile."""
    import torch

    from ovgrasp_studio.generation import pointnet2 as pn

    sa1 = model.encoder.sa1
    centres = pn.gather_points(clouds, pn.farthest_point_sample(clouds, sa1.num_centres))
    idx = pn.ball_query(clouds, centres, sa1.radius, sa1.max_samples)
    grouped = (pn.gather_points(clouds, idx) - centres.unsqueeze(2)) / sa1.radius

    def pooled(g):
        return sa1.mlp(g).amax(dim=2)

    def run(fn):
        fn(grouped).sum().backward()

    out = {"eager_s": _timed(lambda: run(pooled)), "grouped_max_s": _timed(lambda: run(lambda g: pn.grouped_max(sa1.mlp, g)))}
    try:
        compiled = torch.compile(pooled)
        t0 = time.perf_counter()
        run(compiled)
        out["compile_first_call_s"] = time.perf_counter() - t0
        out["compiled_s"] = _timed(lambda: run(compiled))
    except Exception as exc:   # no compiler, unsupported CPU: that is the answer
        out["compile_error"] = f"{type(exc).__name__}: {exc}"[:300]
    return {k: round(v, 4) if isinstance(v, float) else v for k, v in out.items()}


def lockstep(args, datasets, models):
    from ovgrasp_studio.generation.train import TrainConfig, generator_steps

    cfg = TrainConfig(batch_size=args.batch_size, grasps_per_cloud=args.grasps_per_cloud, lr=args.lr,
                      warmup_steps=args.warmup, seed=args.seed)
    runs = {name: generator_steps(datasets[name], train=cfg, steps=args.steps, model=models[name])
            for name in ("before", "after")}
    seconds = {"before": [], "after": []}
    history = {}
    for step in range(args.steps):
        for name in (("before", "after") if step % 2 == 0 else ("after", "before")):
            t0 = time.perf_counter()
            history[name] = next(runs[name])
            seconds[name].append(time.perf_counter() - t0)
        if step % 10 == 0:
            print(f"step {step}: before {seconds['before'][-1]:.2f} s, after {seconds['after'][-1]:.2f} s, "
                  f"loss {history['before']['loss'][-1]:.4f} / {history['after']['loss'][-1]:.4f}", flush=True)
    return seconds, history


def main(argv=None):
    args = parse_args(argv)
    import torch

    torch.set_num_threads(args.threads)
    from ovgrasp_studio.datagen.reader import load_split
    from ovgrasp_studio.generation.model import GeneratorConfig, GraspDiffusionModel
    from ovgrasp_studio.generation.train import generator_batch

    def dataset():
        return load_split(args.data, "train", views_per_instance=4, positives_only=True, seed=args.seed,
                          per_view=True, categories=args.categories)

    t0 = time.perf_counter()
    datasets = {"before": dataset(), "after": dataset()}
    rendered = datasets["before"].prerender(progress=False)
    prerender_s = time.perf_counter() - t0
    models = {}
    for name in ("before", "after"):
        torch.manual_seed(args.seed)
        models[name] = GraspDiffusionModel(GeneratorConfig())
    models["before"].encoder.use_reference_ops()

    probe = [datasets["after"][i] for i in range(args.batch_size)]
    clouds, _ = generator_batch(probe, models["after"].config, np.random.default_rng(0), True, 1)
    ops = op_timings(models["after"], clouds)
    compiled = compile_check(models["after"], clouds) if args.compile_check else None

    seconds, history = lockstep(args, datasets, models)
    skip = min(args.skip_warmup, args.steps - 1)
    s = {k: np.asarray(v[skip:]) for k, v in seconds.items()}
    before, after = float(np.median(s["before"])), float(np.median(s["after"]))
    loss = {k: np.asarray(history[k]["loss"], np.float64) for k in ("before", "after")}
    diff = np.abs(loss["before"] - loss["after"])
    result = {
        "step_s_before": round(before, 4),
        "step_s_after": round(after, 4),
        "speedup": round(before / after, 3),
        "step_s_mean_before": round(float(s["before"].mean()), 4),
        "step_s_mean_after": round(float(s["after"].mean()), 4),
        "speedup_of_means": round(float(s["before"].mean() / s["after"].mean()), 3),
        "steps_per_hour_before": round(3600.0 / float(s["before"].mean()), 1),
        "steps_per_hour_after": round(3600.0 / float(s["after"].mean()), 1),
        "timing": f"median (and mean) seconds per step over steps {skip}-{args.steps}, both paths in lockstep in one "
                  "process; a step includes loading and augmenting its batch",
        "steps": args.steps,
        "batch": {"clouds": args.batch_size, "grasps_per_cloud": args.grasps_per_cloud, "points": 4096},
        "threads": args.threads,
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
        "lr": args.lr, "warmup_steps": args.warmup, "seed": args.seed,
        "categories": args.categories,
        "training_views": len(datasets["before"]),
        "views_rendered_this_run": rendered,
        "prerender_s": round(prerender_s, 1),
        "loss_mean_windows_before": _window_means(loss["before"]),
        "loss_mean_windows_after": _window_means(loss["after"]),
        "loss_abs_diff_max": float(diff.max()),
        "loss_abs_diff_mean": float(diff.mean()),
        "loss_identical_steps": int((diff == 0).sum()),
        "loss_curve_before": [round(float(v), 5) for v in loss["before"]],
        "loss_curve_after": [round(float(v), 5) for v in loss["after"]],
        "step_seconds_before": [round(v, 4) for v in seconds["before"]],
        "step_seconds_after": [round(v, 4) for v in seconds["after"]],
        "op_timings": ops,
        "compile_check": compiled,
        "command": command_line(),
        "machine": machine_info(),
    }
    from ovgrasp_studio.atomic import write_json, write_text

    out = Path(args.out)
    write_json(out, result)
    write_text(out.with_suffix(".md"), report(result))
    print(report(result))
    return result


def report(r: dict) -> str:
    w_b, w_a = r["loss_mean_windows_before"], r["loss_mean_windows_after"]
    rows = "\n".join(f"| {k} | {w_b[k]:.4f} | {w_a[k]:.4f} |" for k in w_b)
    ops = r["op_timings"]
    comp = r.get("compile_check")
    comp_line = ""
    if comp:
        comp_line = ("\n`torch.compile` of the first level's MLP + pooling (forward + backward, one batch): "
                     + (f"eager {comp['eager_s']:.3f} s, compiled {comp['compiled_s']:.3f} s "
                        f"(first call {comp['compile_first_call_s']:.0f} s), grouped_max {comp['grouped_max_s']:.3f} s."
                        if "compiled_s" in comp else f"failed: {comp['compile_error']}") + "\n")
    return f"""# Generator training speed (benchmarks/bench_training_speed.py)

`{r['command']}`

{r['machine']['cpu']}, {r['machine']['cpu_count']} cores, torch {r['machine'].get('torch')}, {r['threads']} torch
thread(s), OMP_WAIT_POLICY={r['omp_wait_policy']}, load average {r['machine']['load_average_1m']} at the end (a shared
machine). Batch {r['batch']['clouds']} clouds x {r['batch']['grasps_per_cloud']} grasps, 4096 points, {r['training_views']}
training views, {r['steps']} steps of each path in lockstep from the same seed and weights.

| | before (reference ops) | after |
|---|---|---|
| seconds a step (median) | {r['step_s_before']:.3f} | {r['step_s_after']:.3f} |
| seconds a step (mean) | {r['step_s_mean_before']:.3f} | {r['step_s_mean_after']:.3f} |
| steps per hour | {r['steps_per_hour_before']:.0f} | {r['steps_per_hour_after']:.0f} |

Speedup {r['speedup']:.2f}x (medians), {r['speedup_of_means']:.2f}x (means); issue 14's target of 3x is
{"met" if r['speedup'] >= 3 else "not met"}. Where the time goes and what did not pay: docs/generation.md, "Training speed".

Loss, mean over windows of steps:

| steps | before | after |
|---|---|---|
{rows}

Per-step losses differ by at most {r['loss_abs_diff_max']:.2e} (mean {r['loss_abs_diff_mean']:.2e}); {r['loss_identical_steps']}
of {r['steps']} steps are bit-identical (the paths differ only in float summation order of the gradients).

One batch, first level: farthest-point sampling {ops['fps_level1_s']:.3f} s; ball query {ops['ball_query_level1_before_s']:.3f} s
before, {ops['ball_query_level1_after_s']:.3f} s after (indices identical: {ops['ball_query_indices_identical']}).
{comp_line}
Views: {r['views_rendered_this_run']} rendered this run ({r['prerender_s']:.0f} s including dataset setup); a run on
a machine that has rendered them reads them from the view cache.
"""


if __name__ == "__main__":
    if sys.argv[1:2] == ["--report-only"]:   # rewrite the .md of an existing result
        import json

        from ovgrasp_studio.atomic import write_text

        path = Path(sys.argv[2])
        write_text(path.with_suffix(".md"), report(json.loads(path.read_text())))
    else:
        main()
