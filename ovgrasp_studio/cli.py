"""The `ovgrasp-studio` command: a thin layer over the Python API.

Every command that prints results takes --json (one JSON document on stdout). Errors caused
by input or setup print `error:` and `hint:` lines on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ovgrasp_studio.errors import OvgraspError


def _emit(args, payload: dict, text: str) -> None:
    print(json.dumps(payload, indent=2) if args.json else text)


# --- objects -----------------------------------------------------------------------------
def cmd_objects_list(args) -> None:
    from ovgrasp_studio.objects.library import list_objects

    infos = list_objects(category=args.category, split=args.split)
    payload = {"objects": [
        {"name": i.name, "category": i.category, "parts": list(i.parts), "split": i.split, "source": i.source}
        for i in infos
    ]}
    by_cat: dict[str, list] = {}
    for i in infos:
        by_cat.setdefault(i.category, []).append(i)
    lines = [f"{len(infos)} objects in {len(by_cat)} categories"]
    for cat, items in sorted(by_cat.items()):
        splits = {s: sum(1 for i in items if i.split == s) for s in sorted({i.split for i in items})}
        split_text = ", ".join(f"{n} {s}" for s, n in splits.items())
        lines.append(f"  {cat:<10} parts: {', '.join(items[0].parts):<24} {split_text}   e.g. {items[0].name}")
    _emit(args, payload, "\n".join(lines))


def cmd_objects_show(args) -> None:
    from ovgrasp_studio.objects.library import load_object
    from ovgrasp_studio.objects.render import save_parts_png

    obj = load_object(args.name)
    out = Path(args.output or f"{obj.name.replace('/', '_')}.png")
    save_parts_png(obj, out)
    extent = (obj.mesh.bounds[1] - obj.mesh.bounds[0]).round(4).tolist()
    payload = {"name": obj.name, "category": obj.category, "parts": list(obj.part_names), "split": obj.split,
               "extent_m": extent, "mass_kg": obj.mass, "faces": len(obj.mesh.faces), "image": str(out.resolve())}
    _emit(args, payload, f"{obj.name}: parts {', '.join(obj.part_names)}, extent {extent} m, "
                         f"mass {obj.mass:.3f} kg -> {out}")


# --- observe / sessions ------------------------------------------------------------------
def cmd_observe(args) -> None:
    from ovgrasp_studio.pipeline.observe import observe_into_session

    result = observe_into_session(args.object, seed=args.seed, n_points=args.points, store_root=args.store)
    _emit(args, result, "\n".join(f"{k}: {v}" for k, v in result.items() if not isinstance(v, (dict, list))))


def cmd_sessions_list(args) -> None:
    from ovgrasp_studio.escape import for_terminal as t
    from ovgrasp_studio.session import SessionStore

    rows, problems = SessionStore(args.store).listing()
    payload = {"sessions": [r.__dict__ for r in rows], "problems": [p.__dict__ for p in problems]}
    # text from session folders is the user's (or someone else's): escaped, one line per session
    text = "\n".join(f"{t(r.id)}  {t(r.kind):<12} {t(r.status):<11} {t(r.object)}  {t(r.instruction)}" for r in rows)
    for p in problems:
        print(f"left out {t(p.id)}: {t(p.reason)}", file=sys.stderr)
    _emit(args, payload, text or "no sessions yet")


def cmd_demo(args) -> None:
    from ovgrasp_studio.pipeline.demo import partial_text, run_demo
    from ovgrasp_studio.process_clock import age_ms
    from ovgrasp_studio.recording import record_result

    started_ms = age_ms()
    result = record_result(run_demo(store_root=args.store, progress=not args.json), store_root=args.store,
                           progress=not args.json)
    _add_process_times(result, started_ms)
    missing = result.get("missing_weights")
    _emit(args, result, partial_text(result, missing) if missing else format_result(result))


# --- run / rerank ------------------------------------------------------------------------
def _params(args):
    from ovgrasp_studio.pipeline.params import PipelineParams

    base = PipelineParams()
    given = {
        "seed": args.seed, "candidates": args.candidates, "steps": args.steps, "sampler": args.sampler,
        "temperature": args.temperature,
        "tau_s": args.tau_s, "delta": args.delta, "r_grip": args.r_grip, "w_sem": args.w_sem,
        "sam_mode": args.sam_mode, "top_band_m": args.top_band,
        "waist": args.waist, "scorer": args.scorer, "n_views": args.views,
    }
    return PipelineParams.from_dict(base.to_dict() | {k: v for k, v in given.items() if v is not None})


def _parts(specs: list[str]) -> dict[str, str]:
    from ovgrasp_studio.pipeline.source import check_part_name

    parts = {}
    for spec in specs or []:
        name, sep, path = spec.partition("=")
        if not sep or not name or not path:
            raise OvgraspError(f"--part {spec!r} is not NAME=FILE", hint="e.g. --part handle=handle.stl")
        if name in parts:
            raise OvgraspError(f"--part {name} is given twice ({parts[name]} and {path})",
                               hint="give each part once; a part made of several files: merge them into one mesh")
        parts[check_part_name(name)] = path
    return parts


def format_result(result: dict) -> str:
    from ovgrasp_studio.pipeline.alignment import distance_text

    lines = [f"instruction  {result['instruction']!r} -> {result['target']['prompt']!r}"]
    best = result["best"]
    if best is None:
        lines.append(f"no grasp     {result['failure']}")
    else:
        lines.append(f"best grasp   #{best['index']} of {result['candidates']}: Score_final {best['score_final']:.3f} "
                     f"(Score_sem {best['score_sem']:.3f}, Score_geo {best['score_geo']:.3f})")
        outcome = best["outcome"]
        if outcome is None:
            lines.append("outcome      not simulated (sensor cloud: no mesh, no ground truth)")
        else:
            held = "held" if outcome["success"] else f"failed: {outcome['reason']}"
            parts = " / ".join(p or "-" for p in outcome["finger_parts"])
            part = result["target"].get("part")
            away = distance_text(outcome.get("contact_dist_m"), part) if part else None
            if away:
                parts += f" ({away})"
            lines.append(f"MuJoCo       {held}; fingers on {parts}; {result['failure_type']}")
    if result.get("grounding"):
        g = result["grounding"]
        lines.append(f"grounding    |P_target| {g.get('target_points', 0)}, on the part: precision {g['precision']:.2f}, "
                     f"IoU {g['iou']:.2f}")
    t = result["timings_ms"]
    apart = ("total", "record", "load", "import", "wall")
    shown = [f"{k} {v:.0f}" for k, v in t.items() if v is not None and k not in apart]
    lines.append("timings ms   " + ", ".join(shown) + (f"; total {t['total']:.0f}" if t.get("total") else ""))
    around = [f"{label} {t[k]:.0f}" for k, label in (("import", "imports"), ("load", "model loading"),
                                                     ("record", "recording"), ("wall", "wall")) if t.get(k) is not None]
    if around:
        lines.append("around ms    " + ", ".join(around))
    lines.append(f"session      {result['path']}")
    lines.append(f"recording    {result['recording'] or 'not written (ovgrasp-studio record SESSION)'}")
    return "\n".join(lines)


def cmd_run(args) -> None:
    from ovgrasp_studio.pipeline.run import resume, run_pipeline
    from ovgrasp_studio.pipeline.source import Source
    from ovgrasp_studio.process_clock import age_ms
    from ovgrasp_studio.recording import record_result

    started_ms = age_ms()                       # the interpreter and the pipeline's modules are loaded

    if args.resume:
        result = resume(args.resume, store_root=args.store, progress=not args.json)
    else:
        chosen = [x for x in (args.object, args.mesh, args.points) if x]
        if len(chosen) != 1:
            raise OvgraspError("give exactly one of --object, --mesh or --points",
                               hint="e.g. ovgrasp-studio run --object mug/003 --instruction 'grasp the mug by its handle'")
        if not args.instruction:
            raise OvgraspError("--instruction is required", hint="e.g. --instruction 'grasp the mug by its handle'")
        if args.object:
            source = Source.library(args.object)
        elif args.mesh:
            source = Source.mesh(args.mesh, _parts(args.part), scale=args.scale)
        else:
            source = Source.points(args.points)
        result = run_pipeline(source, args.instruction, _params(args), store_root=args.store, progress=not args.json)
    record_result(result, store_root=args.store, progress=not args.json)
    _add_process_times(result, started_ms)
    _emit(args, result, format_result(result))


def _add_process_times(result: dict, started_ms: float | None) -> None:
    """The user's stopwatch: interpreter start -> the run's first line (imports), and -> now (wall)."""
    from ovgrasp_studio.process_clock import age_ms

    now = age_ms()
    if started_ms is not None and now is not None:
        result["timings_ms"]["import"] = started_ms
        result["timings_ms"]["wall"] = now


def cmd_rerank(args) -> None:
    from ovgrasp_studio.pipeline.run import rerank
    from ovgrasp_studio.recording import record_result

    result = rerank(args.session, variant=args.name, store_root=args.store, tau_s=args.tau_s, delta=args.delta,
                    r_grip=args.r_grip, w_sem=args.w_sem)
    record_result(result, store_root=args.store, progress=False)
    rows = ["rank  idx  Score_final  Score_sem  Score_geo"] + [
        f"{r['rank']:>4} {r['idx']:>4}  {r['score_final']:>11.3f}  {r['score_sem']:>9.3f}  {r['score_geo']:>9.3f}"
        for r in result["ranking"] if r["rank"] is not None]
    text = format_result(result) + f"\nvariant      {result['variant']} (re-ranked in {result['timings_ms']['rank']:.1f} ms)\n"
    _emit(args, result, text + "\n".join(rows))


def cmd_record(args) -> None:
    from ovgrasp_studio.recording import write_recording

    notes: list = []
    path = write_recording(args.session, store_root=args.store, notes=notes)
    lines = [f"{getattr(n, 'level', 'NOTE')}: {getattr(n, 'text', n)}" for n in notes]
    payload = {"session": args.session, "recording": str(path), "bytes": path.stat().st_size, "notes": lines}
    text = f"recording {path} ({path.stat().st_size / 1e6:.1f} MB)"
    if lines:
        text += "\n" + "\n".join(f"  {line}" for line in lines)
    _emit(args, payload, text)


def cmd_report(args) -> None:
    from ovgrasp_studio.report import write_report

    pdf = args.pdf if args.pdf else False
    path = write_report(args.target[0] if len(args.target) == 1 else list(args.target), args.output,
                        store_root=args.store, failures_only=args.failures, pdf=pdf)
    payload = {"report": str(path.resolve()), "bytes": path.stat().st_size}
    pdf_path = path.with_suffix(".pdf") if pdf is True else (Path(pdf) if pdf else None)
    if pdf_path is not None:
        payload["pdf"] = str(pdf_path.resolve())
    _emit(args, payload, f"report {payload['report']} ({path.stat().st_size / 1e6:.1f} MB)"
                         + (f"\npdf    {payload['pdf']}" if pdf_path is not None else ""))


def cmd_view(args) -> None:
    from ovgrasp_studio.recording import serve_viewer

    serve_viewer(args.session, port=args.port, web_port=args.web_port, store_root=args.store)


def cmd_datagen(args) -> None:
    from ovgrasp_studio.datagen import generate_dataset

    summary = generate_dataset(args.out, categories=args.categories.split(",") if args.categories else None,
                               train_instances=args.train_instances, test_instances=args.test_instances,
                               grasps_per_instance=args.grasps, workers=args.workers, seed=args.seed,
                               progress=not args.json)
    payload = summary.to_dict()
    text = (f"{len(summary.generated)} instances generated, {len(summary.skipped)} already done, "
            f"{len(summary.failed)} failed, {len(summary.short)} short of {args.grasps} positives "
            f"in {summary.seconds:.0f} s on {summary.workers} workers -> {summary.out_dir}")
    for name, error in summary.failed.items():
        text += f"\n  failed {name}: {error}"
    _emit(args, payload, text)


def cmd_train(args) -> None:
    if args.model == "scorer":
        from ovgrasp_studio.grounding.scorer.train import WEIGHTS_DIR, train_scorer

        out = args.out or WEIGHTS_DIR
        kwargs = {} if args.steps is None else {"steps": args.steps}
        record = train_scorer(out, seed=args.seed, progress=not args.json, **kwargs)
        payload = json.loads(json.dumps(record, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v)))
        _emit(args, payload, f"scorer: {record.get('steps', args.steps)} steps -> {out}")
        return
    from ovgrasp_studio.training import train

    record = train(args.model, args.data, out=args.out, steps=args.steps, views_per_instance=args.views,
                   batch_size=args.batch_size, grasps_per_cloud=args.grasps_per_cloud, lr=args.lr,
                   warmup_steps=args.warmup, init=args.init, part_balance=args.part_balance, device=args.device,
                   seed=args.seed, progress=not args.json)
    text = (f"{args.model}: {record['steps']} steps in {record['seconds']:.0f} s, final loss {record['final_loss']:.4f}"
            f" -> {record['weights']} ({record['weights_bytes'] / 1e6:.1f} MB), loss curve {record['loss_plot']}")
    if isinstance(record.get("held_out"), dict) and record["held_out"].get("accuracy") is not None:
        text += f"\nheld-out accuracy {record['held_out']['accuracy']:.3f} on {record['held_out']['n']} grasps"
    _emit(args, record, text)


# --- bench -------------------------------------------------------------------------------
def _csv(text, cast=str, what="value") -> tuple | None:
    if text is None:
        return None
    try:
        return tuple(cast(x.strip()) for x in text.split(",") if x.strip())
    except ValueError:
        raise OvgraspError(f"{text!r} is not a comma-separated list of {what}s", hint="e.g. 5,10,25") from None


def _bench_config(args):
    from ovgrasp_studio.bench.suite import BenchConfig

    pipeline = {"candidates": args.candidates, "steps": args.steps, "sampler": args.sampler,
                "temperature": args.temperature, "n_views": args.views, "top_band_m": args.top_band,
                "waist": args.waist}
    given = {"suite": args.suite, "categories": _csv(args.categories, what="category"),
             "trials_per_category": args.trials_per_category, "seed": args.seed, "steps_trials": args.steps_trials,
             "steps_grid": _csv(args.steps_grid, int, "integer"), "robustness_trials": args.robustness_trials,
             "visible_ratios": _csv(args.visible_ratios, float, "number"),
             "densities": _csv(args.densities, int, "integer"),
             "pipeline": BenchConfig().pipeline_params(**{k: v for k, v in pipeline.items() if v is not None})}
    return BenchConfig(**{k: v for k, v in given.items() if v is not None})


def cmd_bench_run(args) -> None:
    from ovgrasp_studio.bench.executor import make_executor
    from ovgrasp_studio.bench.machine import command_line
    from ovgrasp_studio.bench.methods import resolve_methods
    from ovgrasp_studio.bench.results import new_out
    from ovgrasp_studio.bench.run import run_bench

    config = _bench_config(args)
    methods = resolve_methods(args.methods)
    executor = make_executor(args.executor, workers=args.workers, ray_address=args.ray_address,
                             ray_local=args.ray_local)
    command = command_line(prog="ovgrasp-studio")
    if args.out is None:                     # a new folder; the resume command names it
        args.out = str(new_out())
        command += f" --out {args.out}"
    try:
        result = run_bench(config, args.out, store_root=args.store, executor=executor, methods=methods,
                           command=command, progress=not args.json)
    except KeyboardInterrupt:
        print(f"interrupted; finished trials are kept in {args.out} (the same command resumes, skipping them)",
              file=sys.stderr)
        raise SystemExit(130) from None
    t = result["trials"]
    text = (f"{t['ok']} of {t['total']} trials finished ({result['skipped']} already done, {t['errors']} errors) "
            f"-> {result['out']}\n" + _bench_summary(result["out"]))
    if t["errors"]:
        run = json.loads((Path(result["out"]) / "run.json").read_text())
        text += "\nerrored trials (the same command retries them):\n" + "\n".join(
            f"  {e['trial']}: {e['error']}" for e in run["errors"][:5])
    _emit(args, result, text)


def _bench_summary(out) -> str:
    path = Path(out) / "table2.json"
    if not path.exists():
        return ""
    t2 = json.loads(path.read_text())
    lines = ["method            GSR %   SAR %   H-Mean %   p vs ours"]
    for m in t2.get("order") or list(t2["methods"]):
        r, p = t2["methods"][m], t2["p_values"].get(m)
        lines.append(f"{m:<16} {100 * r['gsr']:6.1f}  {100 * r['sar']:6.1f}  {100 * r['hmean']:8.1f}   "
                     f"{'' if m == 'ours' else ('-' if p is None else f'{p:.2g}')}")
    return "\n".join(lines) + f"\ntables: {Path(out) / 'tables.md'}"


def cmd_bench_tables(args) -> None:
    from ovgrasp_studio.bench.run import tables_for

    changes = {"tau_s": args.tau_s, "delta": args.delta, "r_grip": args.r_grip, "w_sem": args.w_sem}
    command = None
    if any(v is not None for v in changes.values()):
        flags = " ".join(f"--{k.replace('_', '-')} {v:g}" for k, v in changes.items() if v is not None)
        command = f"ovgrasp-studio bench tables {args.run} {flags}"
    written = tables_for(args.run, methods=args.methods, allow_partial=args.partial, progress=not args.json,
                         ranking_changes=changes, command=command)
    _emit(args, {"outputs": written}, "\n".join(written.values()) + "\n" + _bench_summary(args.run))


def cmd_bench_whatif(args) -> None:
    from ovgrasp_studio.atomic import write_json
    from ovgrasp_studio.bench.results import ResultsFolder
    from ovgrasp_studio.bench.whatif import load_engine, time_whatif, whatif

    folder = ResultsFolder.open(args.run, allow_partial=args.partial)
    engine = load_engine(folder, progress=not args.json)
    result = whatif(engine, tau_s=args.tau_s, delta=args.delta, r_grip=args.r_grip, w_sem=args.w_sem)
    if not args.no_timing:
        result["timing"] = time_whatif(engine)
        result["whatif_ms_1000"] = result["timing"]["whatif_ms_1000"]
    result["command"] = folder.run["command"]
    out = folder.path / "whatif_last.json"
    write_json(out, result)
    m, p = result["metrics"], result["params"]
    text = (f"tau_s {p['tau_s']:g}  delta {p['delta']:g}  r_grip {p['r_grip']:g}  w_sem {p['w_sem']:g} over {m['n']} "
            f"trials: GSR {100 * m['gsr']:.1f} %  SAR {100 * m['sar']:.1f} %  H-Mean {100 * m['hmean']:.1f} % "
            f"({result['ms']:.1f} ms)")
    if "timing" in result:
        text += f"\nre-scoring 1000 trials: {result['whatif_ms_1000']:.0f} ms at most (median {result['timing']['median_ms']:.0f} ms)"
    _emit(args, result, text + f"\n-> {out}")


def cmd_bench_sweep(args) -> None:
    from ovgrasp_studio.atomic import write_json
    from ovgrasp_studio.bench.plots import plot_sweep
    from ovgrasp_studio.bench.results import ResultsFolder
    from ovgrasp_studio.bench.sweep import sweep
    from ovgrasp_studio.bench.whatif import load_engine

    folder = ResultsFolder.open(args.run, allow_partial=args.partial)
    engine = load_engine(folder, progress=not args.json)
    result = sweep(engine, taus=_csv(args.tau_s, float, "number"))
    result["command"] = folder.run["command"]
    write_json(folder.path / "sweep.json", result)
    png = plot_sweep(result, folder.path / "sweep.png")
    b = result["best_hmean"]
    text = (f"{len(result['points'])} points over {len(result['taus'])} tau_s x {len(result['w_sems'])} w_sem, "
            f"{len(result['pareto'])} on the Pareto front; best H-Mean {100 * b['hmean']:.1f} % at tau_s {b['tau_s']:g}, "
            f"w_sem {b['w_sem']:g}\n-> {folder.path / 'sweep.json'}, {png}")
    _emit(args, result | {"png": str(png)}, text)


# --- parser -----------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ovgrasp-studio", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    def command(name, func, help, parent=sub):
        p = parent.add_parser(name, help=help, description=help)
        p.add_argument("--json", action="store_true", help="print one JSON document")
        p.set_defaults(func=func)
        return p

    objects = sub.add_parser("objects", help="the object library").add_subparsers(dest="objects_cmd", required=True)
    p = command("list", cmd_objects_list, "list objects with their parts and split", objects)
    p.add_argument("--category")
    p.add_argument("--split", choices=["train", "test", "packaged"])
    p = command("show", cmd_objects_show, "render an object with each part in its own colour", objects)
    p.add_argument("name", help="e.g. mug/003 or packaged/pybullet_mug")
    p.add_argument("-o", "--output", help="PNG path (default NAME.png)")

    p = command("observe", cmd_observe, "render a table-top RGB-D observation into a new session")
    p.add_argument("--object", required=True, help="library object, e.g. mug/003")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--points", type=int, default=4096, help="points in the downsampled cloud")
    p.add_argument("--store", help="session store folder (default ./sessions or $OVGRASP_SESSIONS)")

    sessions = sub.add_parser("sessions", help="the session store").add_subparsers(dest="sessions_cmd", required=True)
    p = command("list", cmd_sessions_list, "list sessions", sessions)
    p.add_argument("--store")

    p = command("demo", cmd_demo, "run the default object and instruction end to end")
    p.add_argument("--store")

    p = command("run", cmd_run, "run the pipeline on an object, a mesh or a sensor cloud into a new session")
    src = p.add_argument_group("source (exactly one)")
    src.add_argument("--object", help="library object, e.g. mug/003")
    src.add_argument("--mesh", help="your mesh (OBJ/STL/GLB/PLY), simulated in MuJoCo")
    src.add_argument("--part", action="append", metavar="NAME=FILE", help="a part mesh of --mesh (repeatable)")
    src.add_argument("--scale", type=float, default=1.0, help="scale of --mesh to metres (e.g. 0.001 for mm)")
    src.add_argument("--points", help="a sensor point cloud (PLY/NPZ): no simulation, no ground truth")
    p.add_argument("--instruction", help='e.g. "grasp the mug by its handle"')
    p.add_argument("--resume", metavar="SESSION", help="continue an interrupted session from its last finished stage")
    p.add_argument("--candidates", type=int, help="K grasp candidates (default 100)")
    p.add_argument("--steps", type=int, help="T denoising steps (default 25)")
    p.add_argument("--sampler", choices=["ddpm", "ddim"])
    p.add_argument("--temperature", type=float, help="DDPM noise scale: 1 = exact reverse process (default 0.5)")
    p.add_argument("--seed", type=int)
    p.add_argument("--views", type=int, help="virtual views of the cloud for grounding (default 6)")
    p.add_argument("--sam-mode", choices=["fast", "everything"])
    p.add_argument("--waist", action=argparse.BooleanOptionalAction, default=None,
                   help="propose a tall object's narrowest section (a bottle's neck) as a mask beside SAM's "
                        "(default on; --no-waist turns it off)")
    p.add_argument("--top-band", type=float, metavar="M",
                   help="thickness of the cloud's top band proposed as a mask beside SAM's (rims; default 0.01, 0 = off)")
    p.add_argument("--scorer", choices=["offline", "clip"])
    for flag in ("--tau-s", "--delta", "--r-grip", "--w-sem"):
        p.add_argument(flag, type=float)
    p.add_argument("--store")

    p = command("rerank", cmd_rerank, "re-rank a session for new ranking parameters (no re-sampling, no re-simulation)")
    p.add_argument("session")
    for flag in ("--tau-s", "--delta", "--r-grip", "--w-sem"):
        p.add_argument(flag, type=float)
    p.add_argument("--name", help="variant name (default from the parameters)")
    p.add_argument("--store")

    p = command("datagen", cmd_datagen, "generate (or resume) the grasp dataset verified in MuJoCo")
    p.add_argument("--out", default="data/grasps", help="dataset folder (default data/grasps)")
    p.add_argument("--categories", help="comma-separated (default the 10 procedural categories)")
    p.add_argument("--train-instances", type=int, default=20)
    p.add_argument("--test-instances", type=int, default=5)
    p.add_argument("--grasps", type=int, default=100, help="verified positives sought per instance")
    p.add_argument("--workers", type=int, help="processes (default: every core)")
    p.add_argument("--seed", type=int, default=0)

    p = command("train", cmd_train, "train the generator, Q_geo (discriminator) or the offline scorer")
    p.add_argument("model", choices=["generator", "discriminator", "scorer"])
    p.add_argument("--data", default="data/grasps", help="datagen output (generator, discriminator)")
    p.add_argument("--out", help="weights path (default the shipped location under ovgrasp_studio/assets)")
    p.add_argument("--steps", type=int, help="optimiser steps (default: generator 3000, discriminator 2000, scorer 1800)")
    p.add_argument("--views", type=int, default=4, help="rendered views per training instance")
    p.add_argument("--batch-size", type=int, help="clouds per step (default 16)")
    p.add_argument("--grasps-per-cloud", type=int, help="grasps drawn per cloud and step (default 8)")
    p.add_argument("--lr", type=float, help="peak AdamW learning rate (default the paper's 1e-4)")
    p.add_argument("--warmup", type=int, help="linear warm-up steps before the cosine decay (default 0)")
    p.add_argument("--init", help="continue from these weights (generator, discriminator)")
    p.add_argument("--part-balance", type=float, default=0.0,
                   help="generator: weight each view's grasps by count(part under the fingers) ** -this "
                        "(0 uniform, default; 1 every part equally often)")
    p.add_argument("--device", default="cpu", help="torch device for the generator and Q_geo, e.g. cuda (default cpu)")
    p.add_argument("--seed", type=int, default=0)

    p = command("report", cmd_report, "write a self-contained HTML (and PDF) report of sessions or a run")
    p.add_argument("target", nargs="+", help="session id(s), or a run folder / run.json with a 'sessions' list")
    p.add_argument("-o", "--output", help="report.html path (default <session>/reports/ or <store>/reports/)")
    p.add_argument("--failures", action="store_true", help="only the cases whose chosen grasp failed")
    p.add_argument("--pdf", nargs="?", const=True, help="also write a PDF (beside the HTML, or at this path)")
    p.add_argument("--store")

    bench = sub.add_parser("bench", help="the paper's benchmark (Sec. IV) on the suite; docs/bench.md").add_subparsers(
        dest="bench_cmd", required=True)
    p = command("run", cmd_bench_run, "run (or resume) the benchmark's trials, then write its tables and plots", bench)
    p.add_argument("--out", help="results folder (default: a new one, runs/bench-<UTC time>); an existing run "
                                 "resumes only with its own configuration")
    p.add_argument("--suite", help="object split: test (held-out, default) or train")
    p.add_argument("--categories", help="comma-separated (default all 10)")
    p.add_argument("--trials-per-category", type=int, help="Table II/III trials per category (default 100, as the paper)")
    p.add_argument("--seed", type=int, help="first trial seed (default 0)")
    p.add_argument("--candidates", type=int, help="K per trial (default 100)")
    p.add_argument("--steps", type=int, help="T per trial (default 25)")
    p.add_argument("--sampler", choices=["ddpm", "ddim"])
    p.add_argument("--temperature", type=float, help="DDPM noise scale: 1 = exact reverse process (default 0.5)")
    p.add_argument("--views", type=int, help="virtual views for grounding (default 6)")
    p.add_argument("--top-band", type=float, metavar="M", help="top-band mask proposal thickness (default 0.01, 0 = off)")
    p.add_argument("--waist", action=argparse.BooleanOptionalAction, default=None,
                   help="the waist mask proposal (default on)")
    p.add_argument("--methods", help="comma-separated subset of Table II's methods (default all; ours always)")
    p.add_argument("--steps-trials", type=int, help="Table IV: trials per (T, sampler) cell (default 0: off)")
    p.add_argument("--steps-grid", help="Table IV's T values (default 5,10,25,50,100)")
    p.add_argument("--robustness-trials", type=int, help="Fig. 2: trials per level (default 0: off)")
    p.add_argument("--visible-ratios", help="Fig. 2a levels (default 1,0.8,0.6,0.4)")
    p.add_argument("--densities", help="Fig. 2b point counts (default 1024,512,256,128)")
    p.add_argument("--executor", default="local", choices=["local", "serial", "ray"],
                   help="local processes (default), this process, or Ray tasks")
    p.add_argument("--workers", type=int, help="local worker processes (default: every core)")
    p.add_argument("--ray-address", help="the Ray cluster to run on, HOST:PORT or ray://HOST:PORT (must answer within 10 s)")
    p.add_argument("--ray-local", action="store_true",
                   help="without --ray-address: start a local Ray, with token authentication (its ports listen on "
                        "every interface; the token keeps others out), stopped at the end")
    p.add_argument("--store")
    p = command("tables", cmd_bench_tables, "(re)write the tables and plots of a finished run", bench)
    p.add_argument("run", help="results folder (or its run.json)")
    p.add_argument("--methods")
    p.add_argument("--partial", action="store_true", help="read an unfinished run's finished trials")
    for flag in ("--tau-s", "--delta", "--r-grip", "--w-sem"):
        p.add_argument(flag, type=float, help="re-rank Table II/III's sessions with this ranking parameter")
    p = command("whatif", cmd_bench_whatif, "re-score a finished run for new ranking parameters (cached outcomes)", bench)
    p.add_argument("run")
    for flag in ("--tau-s", "--delta", "--r-grip", "--w-sem"):
        p.add_argument(flag, type=float)
    p.add_argument("--no-timing", action="store_true", help="skip timing the re-score of 1000 trials")
    p.add_argument("--partial", action="store_true")
    p = command("sweep", cmd_bench_sweep, "the GSR-SAR Pareto curve over w_sem and tau_s (json + png)", bench)
    p.add_argument("run")
    p.add_argument("--tau-s", help="comma-separated tau_s values (default the run's +-0.25 in steps of 0.05)")
    p.add_argument("--partial", action="store_true")

    p = command("record", cmd_record, "(re)write a session's Rerun recording from its stage files")
    p.add_argument("session")
    p.add_argument("--store")
    p = sub.add_parser("view", help="serve a session's recording in Rerun's web viewer on 127.0.0.1")
    p.set_defaults(func=cmd_view)
    p.add_argument("session", help="a session id or an .rrd file")
    p.add_argument("--port", type=int, help="gRPC port (default: a free one)")
    p.add_argument("--web-port", type=int, help="web viewer port (default: a free one)")
    p.add_argument("--store")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except OvgraspError as exc:
        print(f"error: {exc.message}", file=sys.stderr)
        if exc.hint:
            print(f"hint: {exc.hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; finished stages are kept (`run --resume` continues)", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
