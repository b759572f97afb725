"""Markdown tables beside the JSON (``tables.md``), with the command and the machine."""

from __future__ import annotations

from ovgrasp_studio.bench.tables import failure_summary


def pct(x) -> str:
    return "–" if x is None else f"{100 * x:.1f}"


def _p(p) -> str:
    return "–" if p is None else (f"{p:.2g}" if p >= 1e-4 else "<1e-4")


def ranking_changes_md(changes: dict, command: str | None) -> list[str]:
    if not changes:
        return []
    what = ", ".join(f"{k} = {v:g}" for k, v in changes.items())
    return [f"Tables II and III re-rank the run's sessions at {what} (the trials ran at the run's own "
            f"parameters; Table IV and Fig. 2 keep those)" + (f": `{command}`" if command else "") + ".", ""]


def _ci(r: dict, key: str) -> str:
    lo, hi = r["ci"][key]
    return f"{pct(r[key])} [{pct(lo)}, {pct(hi)}]"


def table2_md(t2: dict) -> list[str]:
    lines = ["## Table II: methods, per suite (test figures are on trials asking for a part)", "",
             f"Strict rule: {t2['rules']['strict']}; 2 cm rule: {t2['rules']['2cm']}. Brackets: 95 % bootstrap "
             "intervals clustered by object instance. p: " + t2["paired_test"] + ".", ""]
    for suite, st in t2["suites"].items():
        ch = st["chance"]
        lines += [f"### {suite}: {st['n_trials']} trials on {st['instances']} instances", "",
                  "| method | GSR % | SAR % strict | H-Mean % strict | SAR % 2 cm | H-Mean % 2 cm | n | p vs ours |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for m, r in st["methods"].items():
            lines.append(f"| {r['label']} | {_ci(r, 'gsr')} | {_ci(r, 'sar_strict')} | {_ci(r, 'hmean_strict')} | "
                         f"{pct(r['sar_2cm'])} | {pct(r['hmean_2cm'])} | {r['n']} | "
                         f"{'' if m == 'ours' else _p(st['p_values'].get(m))} |")
        lines += ["", f"Chance (a random MuJoCo-held candidate of the same pools, {ch['held_candidates']} of them): "
                      f"SAR strict {pct(ch['strict'])} %, 2 cm {pct(ch['2cm'])} %.", ""]
        if st["whole_object"]:
            w = st["whole_object"]
            lines += ["Whole-object asks (any held grasp is aligned; not in the figures above): "
                      + "; ".join(f"{m} GSR {pct(r['gsr'])} % of {r['n']}" for m, r in w.items()) + ".", ""]
        if "ours" in st["methods"]:
            lines += [f"Why ours lost: {failure_summary(st['methods']['ours'])}.", ""]
    lines += _targets_md(t2["targets"])
    lines += [f"Trials that errored (not counted): {t2['errors']}.", "",
              "### paper (its own suite; not comparable)", "", "| row | GSR % | SAR % | H-Mean % |", "| --- | --- | --- | --- |"]
    lines += [f"| {k} | {pct(v['gsr'])} | {pct(v['sar'])} | {pct(v['hmean'])} |" for k, v in t2["paper"]["rows"].items()]
    return lines + ["", t2["paper"]["note"] + ".", ""]


def _targets_md(targets: dict) -> list[str]:
    lines = []
    for s in ("seen", "unseen"):
        if s in targets:
            lines.append(f"Targets, {s}: " + "; ".join(
                f"{k} {pct(v['value'])} vs ≥ {pct(v['target'])} " + ("met" if v["met"] else f"(missed by {pct(v['missed_by'])})")
                for k, v in targets[s].items()))
    beats = targets.get("seen_beats_every_row")
    if beats:
        lost = [m for m, v in beats.items() if not v["met"]]
        lines.append("Ours beats every other row on seen strict H-Mean at p < 0.01: "
                     + ("yes" if not lost else "no, not " + ", ".join(
                         f"{m} ({pct(beats[m]['other_hmean'])} %, p {_p(beats[m]['p'])})" for m in lost)))
    return lines + [""] if lines else []


def table3_md(t3: dict) -> list[str]:
    main = [m for m in ("ours", "geometry-only", "antipodal+ours") if t3["rows"] and m in t3["rows"][0]["methods"]]
    head = " | ".join(f"{m} GSR / SAR strict / SAR 2 cm" for m in main)
    lines = ["## Table III: per category and asked part, % (n trials)", "",
             f"| suite | category | part | n | chance strict / 2 cm | {head} | ours' failures |",
             "| --- | --- | --- | --- | --- | " + " | ".join("---" for _ in main) + " | --- |"]
    for row in t3["rows"]:
        ch = row["chance"]
        cells = " | ".join(f"{pct(r['gsr'])} / {pct(r['sar_strict'])} / {pct(r['sar_2cm'])}"
                           for r in (row["methods"].get(m) for m in main) if r is not None)
        fails = ", ".join(f"{k} {v}" for k, v in row["methods"]["ours"]["failure_types"].items() if k != "success") \
            if "ours" in row["methods"] else ""
        lines.append(f"| {row['suite']} | {row['category']} | {row['part']} | {row['n']} | "
                     f"{pct(ch['strict'])} / {pct(ch['2cm'])} | {cells} | {fails} |")
    return lines + ["", "Chance: the share of all MuJoCo-held candidates of the row's sessions aligned by each rule "
                        "(what a random held grasp of the same pool would score); a row whose chance is near 100 % "
                        "tests nothing semantic.", ""]


def _n(row: dict) -> str:
    """A cell's trial count: part asks, and the whole-object asks kept apart."""
    whole = row.get("whole_object") or {}
    return f"{row['n']}" + (f" (+{whole['n']} whole-object, GSR {pct(whole['gsr'])})" if whole.get("n") else "")


def table4_md(t4: dict) -> list[str]:
    lines = ["## Table IV: denoising steps T × sampler (a session per trial; g* simulated alone)", "",
             "Figures over the trials asking for a part; n counts them (whole-object asks apart).", "",
             "| sampler | T | GSR % | SAR % strict | denoising ms | n | paper GSR / SAR (2 cm) / ms (T, DDPM) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for c in t4["cells"]:
        p = t4["paper_ddpm"].get(str(c["steps"]))
        paper = f"{p['gsr']} / {p['sar']} / {p['ms']}" if p else ""
        ms = "–" if c["denoise_ms"] is None else f"{c['denoise_ms']:.0f}"
        lines.append(f"| {c['sampler']} | {c['steps']} | {pct(c['gsr'])} | {pct(c['sar_strict'])} | {ms} | {_n(c)} "
                     f"| {paper} |")
    return lines + [""]


def robustness_md(rob: dict) -> list[str]:
    lines = ["## Fig. 2: robustness", "", "| visible surface ratio | GSR % | SAR % strict | H-Mean % strict | n |",
             "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['visible_ratio']:.2f} | {pct(r['gsr'])} | {pct(r['sar_strict'])} | {pct(r['hmean_strict'])} | {_n(r)} |"
              for r in rob["visible_surface"]]
    lines += ["", "| points | GSR % | SAR % strict | H-Mean % strict | n |", "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['n_points']} | {pct(r['gsr'])} | {pct(r['sar_strict'])} | {pct(r['hmean_strict'])} | {_n(r)} |"
              for r in rob["point_density"]]
    if rob.get("depth_noise"):
        lines += ["", "| depth noise (x sensor model) | GSR % | SAR % strict | H-Mean % strict | n |",
                  "| --- | --- | --- | --- | --- |"]
        lines += [f"| {r['depth_noise_scale']:g} | {pct(r['gsr'])} | {pct(r['sar_strict'])} | {pct(r['hmean_strict'])} "
                  f"| {_n(r)} |" for r in rob["depth_noise"]]
    return lines + [""]


def extras_md(evaluator: dict, lat: dict, timing: dict | None) -> list[str]:
    lines = ["## Q_geo as a classifier of MuJoCo success (generated candidates)", ""]
    if evaluator.get("accuracy") is None:
        lines.append("no judged candidates")
    else:
        lines.append(f"accuracy {pct(evaluator['accuracy'])} % (balanced {pct(evaluator['balanced_accuracy'])} %) on "
                     f"{evaluator['n']} candidates, {pct(evaluator['positive_rate'])} % of them held; paper 83.56 %")
    lines += ["", "## Latency (median per trial, ms)", "", "| group | ms | paper ms |", "| --- | --- | --- |"]
    for g, ms in lat["grouped_median_ms"].items():
        lines.append(f"| {g} | {ms:.0f} | {lat['paper_ms'][g]} |")
    lines += [f"| total (the four) | {lat['grouped_total_ms']:.0f} | {lat['paper_ms']['total']} |",
              f"| simulate (MuJoCo judging, all K) | {lat['stage_median_ms'].get('simulate', 0):.0f} | – |", "",
              lat["note"] + ".", ""]
    if timing:
        lines += ["## What-if", "", f"re-scoring 1000 trials: {timing['whatif_ms_1000']:.0f} ms at most over "
                  f"{len(timing['per_move_ms'])} moves (median {timing['median_ms']:.0f} ms); "
                  f"{timing['distinct_sessions']} distinct sessions"
                  + (" replicated to 1000" if timing["replicated"] else ""), ""]
    return lines


def document(run: dict, sections: list[list[str]]) -> str:
    m = run["machine"]
    commands = run.get("commands") or [run["command"]]
    head = ["# Benchmark results", "", f"command: `{run['command']}`", ""]
    if len(commands) > 1:
        head += [f"made by {len(commands)} invocations (resumed):", ""] + [f"- `{c}`" for c in commands] + [""]
    head += [f"machine: {m.get('cpu')} × {m.get('cpu_count')} cores, {m.get('platform')}, Python {m.get('python')}, "
             f"torch {m.get('torch', '?')}, load {m.get('load_average_1m')} at {m.get('date')}", "",
             f"trials: {run.get('trials', {})}; sessions in `{run['store']}`", ""]
    if run.get("errors"):
        head += [f"**{len(run['errors'])} trial(s) errored** (not in any metric; a resumed run retries them):", ""]
        head += [f"- `{e['trial']}`: {e['error']}" for e in run["errors"][:10]] + [""]
    return "\n".join(head + [line for s in sections for line in s]) + "\n"
