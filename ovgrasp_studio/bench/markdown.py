"""Markdown tables beside the JSON (``tables.md``), with the command and the machine."""

from __future__ import annotations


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


def table2_md(t2: dict) -> list[str]:
    lines = ["## Table II: methods (re-rankings of the same sessions)", "",
             "| method | GSR % | SAR % | H-Mean % | SAR % fingers on part | n | p (paired t vs ours) "
             "| paper GSR / SAR / H |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for m, r in t2["methods"].items():
        p = t2["paper"][m]
        lines.append(f"| {r['label']} | {pct(r['gsr'])} | {pct(r['sar'])} | {pct(r['hmean'])} | "
                     f"{pct(r.get('sar_fingers_on_part'))} | {r['n']} | "
                     f"{_p(t2['p_values'].get(m)) if m != 'ours' else ''} | "
                     + (f"{pct(p['gsr'])} / {pct(p['sar'])} / {pct(p['hmean'])} |" if p else "– |"))
    lines += ["", "Targets for ours: " + "; ".join(
        f"{k.upper()} {pct(v['value'])} vs ≥ {pct(v['target'])} "
        + ("met" if v["met"] else f"(missed by {pct(v['missed_by'])} points)")
        for k, v in t2["targets"].items()), ""]
    lines += ["SAR: held grasps whose two finger contacts lie within 2 cm of the asked-for part's surface "
              "(Sec. IV-B); \"fingers on part\": both contacts on the part's own faces.", ""]
    if t2["pattern"]:
        lines.append("Pattern: " + "; ".join(f"{k}: {'yes' if v else 'no'}" for k, v in t2["pattern"].items()))
    lines += ["", f"Why: {t2['why']}.", f"Trials that errored (not counted): {t2['errors']}.", ""]
    return lines


def table3_md(t3: dict) -> list[str]:
    methods = list(t3["average"])
    head = " | ".join(f"{m} GSR | {m} SAR" for m in methods)
    lines = ["## Table III: per category, count (%)", "", f"| category | n | {head} |",
             "| --- | --- | " + " | ".join("--- | ---" for _ in methods) + " |"]
    rows = list(t3["categories"].items()) + [("average", t3["average"])]
    for c, by_m in rows:
        n = by_m[methods[0]]["n"]
        cells = " | ".join(f"{r['held']} ({pct(r['gsr'])}) | {r['held_on_part']} ({pct(r['sar'])})"
                           for r in (by_m[m] for m in methods))
        lines.append(f"| {c} | {n} | {cells} |")
    return lines + ["", "SAR counts are held grasps with both contacts within 2 cm of the asked-for part; SAR % is of the held grasps.", ""]


def table4_md(t4: dict) -> list[str]:
    lines = ["## Table IV: denoising steps T × sampler (separate sessions, re-generated and re-simulated)", "",
             "| sampler | T | GSR % | SAR % | denoising ms | n | paper GSR / SAR / ms (T, DDPM) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for c in t4["cells"]:
        p = t4["paper_ddpm"].get(str(c["steps"]))
        paper = f"{p['gsr']} / {p['sar']} / {p['ms']}" if p else ""
        ms = "–" if c["denoise_ms"] is None else f"{c['denoise_ms']:.0f}"
        lines.append(f"| {c['sampler']} | {c['steps']} | {pct(c['gsr'])} | {pct(c['sar'])} | {ms} | {c['n']} "
                     f"| {paper} |")
    return lines + [""]


def robustness_md(rob: dict) -> list[str]:
    lines = ["## Fig. 2: robustness", "", "| visible surface ratio | GSR % | SAR % | H-Mean % | n |",
             "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['visible_ratio']:.2f} | {pct(r['gsr'])} | {pct(r['sar'])} | {pct(r['hmean'])} | {r['n']} |"
              for r in rob["visible_surface"]]
    lines += ["", "| points | GSR % | SAR % | H-Mean % | n |", "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['n_points']} | {pct(r['gsr'])} | {pct(r['sar'])} | {pct(r['hmean'])} | {r['n']} |"
              for r in rob["point_density"]]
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
