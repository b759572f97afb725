"""`ovgrasp-studio bench run | tables | whatif | sweep`: the paper's Sec. IV protocol (docs/bench.md).
Every BenchConfig field, its pipeline's included, is a flag of `bench run`."""

from __future__ import annotations

import json
import sys
from dataclasses import fields
from pathlib import Path

from ovgrasp_studio.bench.suite import BenchConfig
from ovgrasp_studio.cli.common import add_command, add_store, emit
from ovgrasp_studio.cli.flags import add_flags, csv, given
from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.ranking import RankingParams

RANKING_FIELDS = tuple(f.name for f in fields(RankingParams))
PIPELINE = "pipeline."                          # dest prefix of the trials' pipeline flags
# a trial's seed is the suite's seed plus its index: the nested pipeline's own seed is never used
NOT_FLAGS = ("seed",)


def config_from(args) -> BenchConfig:
    pipeline = BenchConfig().pipeline_params(**given(args, PipelineParams, dest_prefix=PIPELINE))
    return BenchConfig(**given(args, BenchConfig), pipeline=pipeline)


def cmd_run(args) -> None:
    from ovgrasp_studio.bench.executor import make_executor
    from ovgrasp_studio.bench.machine import command_line
    from ovgrasp_studio.bench.methods import resolve_methods
    from ovgrasp_studio.bench.results import new_out
    from ovgrasp_studio.bench.run import run_bench

    config = config_from(args)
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
        from ovgrasp_studio.escape import for_terminal

        print(f"interrupted; finished trials are kept in {for_terminal(args.out)} (the same command resumes, "
              "skipping them)", file=sys.stderr)
        raise SystemExit(130) from None
    t = result["trials"]
    text = (f"{t['ok']} of {t['total']} trials finished ({result['skipped']} already done, {t['errors']} errors) "
            f"-> {result['out']}\n" + _bench_summary(result["out"]))
    if t["errors"]:
        run = json.loads((Path(result["out"]) / "run.json").read_text())
        from ovgrasp_studio.escape import for_terminal    # errors quote inputs and files: one escaped line each

        text += "\nerrored trials (the same command retries them):\n" + "\n".join(
            f"  {for_terminal(e['trial'])}: {for_terminal(e['error'])}" for e in run["errors"][:5])
    emit(args, result, text)


def _bench_summary(out) -> str:
    path = Path(out) / "table2.json"
    if not path.exists():
        return ""
    t2 = json.loads(path.read_text())
    lines = []
    for suite, st in t2["suites"].items():
        lines += [f"{suite} ({st['n_trials']} part asks)", "method                      GSR %   SAR % strict   H-Mean % strict"
                  "   SAR % 2 cm   p vs ours"]
        for m in [m for m in t2["order"] if m in st["methods"]]:
            r, p = st["methods"][m], st["p_values"].get(m)
            lines.append(f"{m:<26} {100 * r['gsr']:6.1f}  {100 * r['sar_strict']:13.1f}  {100 * r['hmean_strict']:15.1f}"
                         f"  {100 * r['sar_2cm']:11.1f}   {'' if m == 'ours' else ('-' if p is None else f'{p:.2g}')}")
    return "\n".join(lines) + f"\ntables: {Path(out) / 'tables.md'}"


def cmd_tables(args) -> None:
    from ovgrasp_studio.bench.run import tables_for

    changes = {f: getattr(args, f) for f in RANKING_FIELDS}
    command = None
    if any(v is not None for v in changes.values()):
        flags = " ".join(f"--{k.replace('_', '-')} {v:g}" for k, v in changes.items() if v is not None)
        command = f"ovgrasp-studio bench tables {args.run} {flags}"
    written = tables_for(args.run, methods=args.methods, allow_partial=args.partial, progress=not args.json,
                         ranking_changes=changes, command=command)
    emit(args, {"outputs": written}, "\n".join(written.values()) + "\n" + _bench_summary(args.run))


def cmd_whatif(args) -> None:
    from ovgrasp_studio.atomic import write_json
    from ovgrasp_studio.bench.results import ResultsFolder
    from ovgrasp_studio.bench.whatif import load_engine, time_whatif, whatif

    folder = ResultsFolder.open(args.run, allow_partial=args.partial)
    engine = load_engine(folder, progress=not args.json)
    result = whatif(engine, **{f: getattr(args, f) for f in RANKING_FIELDS})
    if not args.no_timing:
        result["timing"] = time_whatif(engine)
        result["whatif_ms_1000"] = result["timing"]["whatif_ms_1000"]
    result["command"] = folder.run["command"]
    out = folder.path / "whatif_last.json"
    write_json(out, result, root=folder.path)
    m, p = result["metrics"], result["params"]
    text = (f"tau_s {p['tau_s']:g}  delta {p['delta']:g}  r_grip {p['r_grip']:g}  w_sem {p['w_sem']:g} over {m['n']} "
            f"trials: GSR {100 * m['gsr']:.1f} %  SAR {100 * m['sar']:.1f} %  H-Mean {100 * m['hmean']:.1f} % "
            f"({result['ms']:.1f} ms)")
    if "timing" in result:
        text += f"\nre-scoring 1000 trials: {result['whatif_ms_1000']:.0f} ms at most (median {result['timing']['median_ms']:.0f} ms)"
    emit(args, result, text + f"\n-> {out}")


def cmd_sweep(args) -> None:
    from ovgrasp_studio.atomic import write_json
    from ovgrasp_studio.bench.plots import plot_sweep
    from ovgrasp_studio.bench.results import ResultsFolder
    from ovgrasp_studio.bench.sweep import sweep
    from ovgrasp_studio.bench.whatif import load_engine

    folder = ResultsFolder.open(args.run, allow_partial=args.partial)
    engine = load_engine(folder, progress=not args.json)
    result = sweep(engine, taus=csv(args.tau_s, float, "number"))
    result["command"] = folder.run["command"]
    write_json(folder.path / "sweep.json", result, root=folder.path)
    png = plot_sweep(result, folder.path / "sweep.png")
    b = result["best_hmean"]
    text = (f"{len(result['points'])} points over {len(result['taus'])} tau_s x {len(result['w_sems'])} w_sem, "
            f"{len(result['pareto'])} on the Pareto front; best H-Mean {100 * b['hmean']:.1f} % at tau_s {b['tau_s']:g}, "
            f"w_sem {b['w_sem']:g}\n-> {folder.path / 'sweep.json'}, {png}")
    emit(args, result | {"png": str(png)}, text)


def register(sub) -> None:
    bench = sub.add_parser("bench", help="the paper's benchmark (Sec. IV) on the suite; docs/bench.md").add_subparsers(
        dest="bench_cmd", required=True)
    p = add_command(bench, "run", cmd_run, "run (or resume) the benchmark's trials, then write its tables and plots")
    p.add_argument("--out", help="results folder (default: a new one, runs/bench-<UTC time>); an existing run "
                                 "resumes only with its own configuration")
    add_flags(p, BenchConfig)
    add_flags(p, PipelineParams, defaults=BenchConfig().pipeline, skip=NOT_FLAGS, dest_prefix=PIPELINE)
    p.add_argument("--methods", help="comma-separated subset of Table II's methods (default all; ours always)")
    p.add_argument("--executor", default="local", choices=["local", "serial", "ray"],
                   help="local processes (default), this process, or Ray tasks")
    p.add_argument("--workers", type=int, help="local worker processes (default: every core)")
    p.add_argument("--ray-address", help="the Ray cluster to run on, HOST:PORT or ray://HOST:PORT (must answer within 10 s)")
    p.add_argument("--ray-local", action="store_true",
                   help="without --ray-address: start a local Ray, with token authentication (its ports listen on "
                        "every interface; the token keeps others out), stopped at the end")
    add_store(p)
    p = add_command(bench, "tables", cmd_tables, "(re)write the tables and plots of a finished run")
    p.add_argument("run", help="results folder (or its run.json)")
    p.add_argument("--methods")
    p.add_argument("--partial", action="store_true", help="read an unfinished run's finished trials")
    add_flags(p, RankingParams, default_note="the run's own; given: re-rank Table II/III's sessions with it")
    p = add_command(bench, "whatif", cmd_whatif, "re-score a finished run for new ranking parameters (cached outcomes)")
    p.add_argument("run")
    add_flags(p, RankingParams, default_note="the run's own")
    p.add_argument("--no-timing", action="store_true", help="skip timing the re-score of 1000 trials")
    p.add_argument("--partial", action="store_true")
    p = add_command(bench, "sweep", cmd_sweep, "the GSR-SAR Pareto curve over w_sem and tau_s (json + png)")
    p.add_argument("run")
    p.add_argument("--tau-s", help="comma-separated tau_s values (default the run's +-0.25 in steps of 0.05)")
    p.add_argument("--partial", action="store_true")
