"""`bench run`: run (or resume) the suite's trials, then write every table and figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ovgrasp_studio.atomic import write_json, write_text
from ovgrasp_studio.bench import markdown, plots, tables
from ovgrasp_studio.bench.executor import make_executor
from ovgrasp_studio.bench.machine import command_line, machine_info
from ovgrasp_studio.bench.methods import METHODS, NO_CANDIDATES, method_verdicts, resolve_methods
from ovgrasp_studio.bench.results import ResultsFolder, new_out
from ovgrasp_studio.bench.schema import RUN_FILE, read_json
from ovgrasp_studio.bench.suite import BenchConfig
from ovgrasp_studio.bench.trial import run_trial
from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.simulation.outcome import check_protocol
from ovgrasp_studio.simulation.params import TRIAL_PROTOCOL


def run_bench(config: BenchConfig, out=None, *, store_root=None, executor=None, methods=None,
              command: str | None = None, progress: bool = True, trial_fn=run_trial,
              whatif_timing: bool = True) -> dict:
    """Run every trial of ``config`` not yet finished in ``out``, then write the outputs."""
    from ovgrasp_studio.session import SessionStore

    methods = resolve_methods(methods)
    out = new_out() if out is None else out
    store = SessionStore(store_root).root
    executor = executor or make_executor("local")
    refuse_other_protocol(out)
    folder = ResultsFolder.for_run(out, config, store, command=command or command_line(prog="ovgrasp-studio"),
                                   machine=machine_info())
    try:
        folder.run["trial_protocol"] = TRIAL_PROTOCOL
        records = folder.records()
        trials = folder.trials()
        todo = [t.to_dict() for t in running_order(trials) if records.get(t.id, {}).get("status") != "ok"]
        folder.run["executor"] = {"name": executor.name, "workers": executor.workers}
        folder.save_run()
        errors = 0
        from ovgrasp_studio.progress import bar as progress_bar

        with progress_bar(len(trials), "trials", unit="trial", initial=len(trials) - len(todo),
                          enabled=progress) as bar:
            for record in executor.map(todo, str(store), trial_fn):
                folder.save_trial(record)
                errors += record["status"] != "ok"
                bar.update(1)
                bar.set_postfix(errors=errors)
        counts = folder.finish()
        folder.run["executor"]["workers"] = executor.workers
        folder.save_run()
    finally:
        folder.release()
    outputs = write_outputs(folder, methods=methods, progress=progress, whatif_timing=whatif_timing)
    return {"out": str(folder.path), "trials": counts, "skipped": len(trials) - len(todo), "outputs": outputs}


def running_order(trials: list) -> list:
    """The order trials run in: kind by kind, and within a kind the i-th trial of every category
    before any (i+1)-th, so a run stopped early (or read with --partial) covers every category
    evenly. The trial list itself, and so every trial's id and seed, stays as built."""
    from ovgrasp_studio.bench.suite import KINDS

    return sorted(trials, key=lambda t: (KINDS.index(t.kind), int(t.id.rsplit("-", 1)[1])))


def run_protocol(run: dict) -> int:
    """The trial protocol a results folder's run.json was judged by (folders before protocol 2: 1)."""
    return int(run.get("trial_protocol", 1))


def refuse_other_protocol(out) -> None:
    """A results folder whose trials another trial protocol judged is never resumed with this one."""
    run_file = Path(out).expanduser() / RUN_FILE
    if not run_file.exists():
        return
    old = run_protocol(read_json(run_file, "benchmark run file"))
    if old != TRIAL_PROTOCOL:
        raise InvalidInputError(
            f"{out} holds a run judged by trial protocol {old}; this version judges by protocol {TRIAL_PROTOCOL} "
            "and never mixes the two in one run",
            hint=f"its tables can still be re-read (ovgrasp-studio bench tables {out}); start the new protocol's run "
                 "in a new --out (docs/simulation.md, 'Protocols')")


def _row_suite(r: dict) -> str:
    """A trial record's suite (records made before suites were kept: its category's)."""
    from ovgrasp_studio.bench.suite import category_suite

    return r.get("suite") or category_suite(r["category"])


def _no_candidate_row(r: dict, methods, pair: dict | None) -> dict:
    """A main trial whose method stopped before any candidate (the scene segmentation found no
    table): every row of its session gives no grasp, and its pool holds nothing held. The paired
    antipodal trial saw the same observation, so it stopped there too."""
    from ovgrasp_studio.bench.judging import AskJudge

    return {"trial": r["trial"], "category": r["category"], "suite": _row_suite(r),
            "object": r["object"], "part": r["part"], "instruction": r["instruction"], "session": None,
            "antipodal_session": pair and pair.get("session"), "methods": {m: AskJudge.no_grasp() for m in methods},
            "chance": {"held": 0, "strict": 0, "paper": 0}}


def main_rows(folder: ResultsFolder, methods, progress: bool = False,
              ranking_changes: dict | None = None) -> tuple[list[dict], dict]:
    """Per main trial: every method's verdict against the asked part, with the paired antipodal
    trial's rows when it ran; and Q_geo's predictions against MuJoCo (diffusion candidates)."""
    from ovgrasp_studio.bench.judging import AskJudge
    from ovgrasp_studio.pipeline.live import LiveSession
    from ovgrasp_studio.progress import bar as progress_bar
    from ovgrasp_studio.simulation.table import BELOW_TABLE

    records = folder.ok_records("main")
    antipodal = {r["trial"].replace("antipodal-", "main-", 1): r for r in folder.ok_records("antipodal")}
    rows, q_all, s_all, outcome_lists = [], [], [], []

    def load(r):
        try:
            return LiveSession.load(r["session"], folder.store_root)
        except OvgraspError as exc:
            raise OvgraspError(f"trial {r['trial']}: {exc.message}", hint=exc.hint or
                               f"its session should be in {folder.store_root}; delete "
                               f"{folder.path}/trials/{r['trial']}.json to re-run it") from None

    bar = progress_bar(len(records), "re-ranking sessions", unit="session", enabled=progress)
    for r in records:
        bar.update(1)
        pair = antipodal.get(r["trial"])
        if r.get("no_candidates"):          # the method gave no grasp before any candidate existed (no table)
            rows.append(_no_candidate_row(r, methods, pair))
            continue
        live = load(r)
        paired = None if pair is None else (NO_CANDIDATES if pair.get("no_candidates") else load(pair))
        meant = r.get("meant")
        judge = AskJudge.of(live, r["part"], meant)      # once: the methods' verdicts and the chance counts
        rows.append({"trial": r["trial"], "category": r["category"], "suite": _row_suite(r),
                     "object": r["object"], "part": r["part"], "instruction": r["instruction"],
                     "session": r["session"], "antipodal_session": pair and pair["session"],
                     "methods": method_verdicts(live, r["part"], methods, ranking_changes, antipodal=paired,
                                                judge=judge, meant=meant),
                     "chance": judge.chance()})
        if live.outcomes is not None:
            outcome_lists.append(live.outcomes)
            judged = [i for i, o in enumerate(live.outcomes) if o.get("detail") != BELOW_TABLE]
            q_all.append(np.asarray(live.files.q_geo())[judged])
            s_all.append(np.array([bool(live.outcomes[i]["success"]) for i in judged]))
    bar.close()
    check_protocol((o for live_outcomes in outcome_lists for o in live_outcomes[:1]), str(folder.path),
                   expected=run_protocol(folder.run))
    q = np.concatenate(q_all) if q_all else np.zeros(0)
    s = np.concatenate(s_all) if s_all else np.zeros(0, bool)
    return rows, tables.qgeo_accuracy(q, s)


def write_outputs(folder: ResultsFolder, *, methods=METHODS, progress: bool = False,
                  whatif_timing: bool = True, ranking_changes: dict | None = None,
                  command: str | None = None) -> dict:
    """table2/3/4.json, robustness.json, evaluator.json, latency.json, whatif.json, tables.md, PNGs.

    ``ranking_changes`` re-rank Table II/III's sessions at other ranking parameters (as every
    method already re-ranks them); Table IV and Fig. 2 keep each trial's own verdict, made at
    the run's parameters. ``command``: the `bench tables` invocation that did so."""
    changes = {k: v for k, v in (ranking_changes or {}).items() if v is not None}
    out = folder.path
    stamp = {"schema": folder.run["schema"], "command": folder.run["command"], "machine": folder.run["machine"],
             "run": str(out), "ranking_changes": changes or None, "tables_command": command,
             "trial_protocol": run_protocol(folder.run)}
    written: dict[str, str] = {}

    def save(name, obj):
        write_json(out / name, stamp | obj, root=out)
        written[name] = str(out / name)

    errors = folder.run.get("trials", {}).get("errors", 0)
    rows, evaluator = main_rows(folder, methods, progress, changes)
    sections = []
    if rows:
        t2, t3 = tables.table2(rows, methods, errors), tables.table3(rows, methods)
        save("table2.json", t2)
        save("table3.json", t3)
        save("verdicts.json", {"trials": rows})
        written["table2.png"] = str(plots.plot_table2(t2, out / "table2.png"))
        sections += [markdown.ranking_changes_md(changes, command), markdown.table2_md(t2), markdown.table3_md(t3)]
    steps = folder.ok_records("steps")
    if steps:
        t4 = tables.table4(steps)
        save("table4.json", t4)
        written["table4.png"] = str(plots.plot_table4(t4, out / "table4.png"))
        sections.append(markdown.table4_md(t4))
    visible, density, noise = folder.ok_records("visible"), folder.ok_records("density"), folder.ok_records("noise")
    if visible or density or noise:
        rob = tables.robustness(visible, density, noise)
        save("robustness.json", rob)
        written["robustness.png"] = str(plots.plot_robustness(rob, out / "robustness.png"))
        sections.append(markdown.robustness_md(rob))
    lat = tables.latency(folder.ok_records("main"))
    save("evaluator.json", evaluator)
    save("latency.json", lat)
    timing = None
    if whatif_timing and rows:
        from ovgrasp_studio.bench.whatif import load_engine, time_whatif

        timing = time_whatif(load_engine(folder))
        save("whatif.json", {"timing": timing, "whatif_ms_1000": timing["whatif_ms_1000"]})
    sections.append(markdown.extras_md(evaluator, lat, timing))
    write_text(out / "tables.md", markdown.document(folder.run, sections), root=out)
    written["tables.md"] = str(out / "tables.md")
    return written


def tables_for(path, *, methods=None, allow_partial: bool = False, progress: bool = False,
               ranking_changes: dict | None = None, command: str | None = None) -> dict:
    """`bench tables RUN`: (re)write the outputs of a finished run (optionally re-ranked)."""
    folder = ResultsFolder.open(Path(path), allow_partial=allow_partial)
    return write_outputs(folder, methods=resolve_methods(methods), progress=progress,
                         ranking_changes=ranking_changes, command=command)
