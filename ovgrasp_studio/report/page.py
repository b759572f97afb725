"""The report as one self-contained HTML document: inline CSS, PNGs as data: URIs, no
scripts, no external links, so it opens offline and from an e-mail attachment. Every piece
of text that comes from a session or a user is escaped (escape.for_html: html.escape of the text
with its control characters, ANSI escapes and bidi controls shown as escapes)."""

from __future__ import annotations

import time

from ovgrasp_studio.escape import for_html
from ovgrasp_studio.report.figures import png_base64

CSS = """
body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:24px;color:#1f2328;max-width:1280px}
h1{font-size:22px}h2{font-size:17px;margin-top:36px;border-top:1px solid #d0d7de;padding-top:14px}
h3{font-size:14px;margin:14px 0 6px}
table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #d0d7de;padding:3px 8px;text-align:left}
th{background:#f6f8fa}.muted{color:#57606a}.figs{display:flex;flex-wrap:wrap;gap:8px;align-items:flex-start}
figure{margin:0}figcaption{font-size:11px;color:#57606a;max-width:420px}
.badge{color:#fff;border-radius:4px;padding:1px 6px;font-size:12px}
code{font-size:12px}
"""
COLORS = {"success": "#1a7f37", "semantic_miss": "#9a6700", "geometric_miss": "#cf222e",
          "grounding_miss": "#8250df", "unjudged": "#57606a"}
FAILURE_TYPES = ("grounding_miss", "semantic_miss", "geometric_miss", "success", "unjudged")


def esc(value) -> str:
    return for_html(value)


def badge(kind: str) -> str:
    return f'<span class="badge" style="background:{COLORS.get(kind, "#57606a")}">{esc(kind)}</span>'


def figure(image, caption: str, width: int | None = None) -> str:
    size = f' width="{int(width)}"' if width else ""
    return (f'<figure><img alt="{esc(caption)}" src="data:image/png;base64,{png_base64(image)}"{size}/>'
            f"<figcaption>{esc(caption)}</figcaption></figure>")


def table(header, rows, raw_columns=()) -> str:
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{c if i in raw_columns else esc(c)}</td>" for i, c in enumerate(r))
                   + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def summary_table(cases) -> str:
    """Counts of failure type (rows) by category (columns), with totals."""
    categories = sorted({c.category for c in cases})
    counts = {}
    for c in cases:
        counts[(c.failure_type, c.category)] = counts.get((c.failure_type, c.category), 0) + 1
    types = [t for t in FAILURE_TYPES if any(k[0] == t for k in counts)]
    types += sorted({k[0] for k in counts} - set(types))
    rows = [[badge(t)] + [counts.get((t, cat), 0) for cat in categories] + [sum(counts.get((t, cat), 0)
                                                                              for cat in categories)] for t in types]
    rows.append(["<b>total</b>"] + [sum(1 for c in cases if c.category == cat) for cat in categories] + [len(cases)])
    return table(["failure type"] + categories + ["total"], rows, raw_columns=(0,))


def case_index(cases) -> str:
    rows = [[f'<a href="#case-{i}">{i + 1}</a>', esc(c.session_id), esc(c.category), esc(c.instruction),
             badge(c.failure_type)] for i, c in enumerate(cases)]
    return table(["#", "session", "category", "instruction", "failure type"], rows, raw_columns=(0, 1, 2, 3, 4))


def case_section(i: int, case, figs: dict) -> str:
    p, v = case.params, case.verdict
    target = case.target
    best = v.get("best")
    outcome = case.outcome(best) if best is not None else None
    detail = (outcome or {}).get("detail")
    facts = [
        ("instruction", esc(case.instruction)),
        ("target", f"{esc(target.get('object'))} / {esc(target.get('part') or '(whole object)')} "
                   f"<span class='muted'>(scorer prompt: {esc(target.get('prompt', ''))})</span>"),
        ("object", f"{esc(case.object_name)} ({esc(case.category)})"),
        ("parameters", esc(f"tau_s = {p.tau_s:g}, delta = {p.delta:g} m, r_grip = {p.r_grip:g} m, "
                           f"w_sem = {p.w_sem:g}, w_geo = {p.w_geo:g}")),
        ("P_target", esc(f"{case.ranking.target_size} points")),
        ("g*", esc("none — " + (case.ranking.failure or "no feasible candidate")) if best is None else
         esc(f"candidate {best}: Score_final {case.ranking.score_final[best]:.3f} "
             f"(sem {case.ranking.score_sem[best]:.3f}, geo {case.ranking.score_geo[best]:.3f})")),
        *([("ranking", esc(case.ranking.note))] if case.ranking.note else []),   # the geometry-only fallback
        ("outcome", esc(case.outcome_words(None) + (f" — {detail}" if detail else ""))),
        ("grounding", esc(_grounding_text(v.get("grounding") or {}))),
        ("failure type", badge(case.failure_type)),
    ]
    fact_rows = "".join(f"<tr><th>{esc(k)}</th><td>{val}</td></tr>" for k, val in facts)
    cand = table(["rank", "candidate", "Score_final", "Score_sem", "Score_geo", "|C(g)|", "outcome", "type"],
                 [[r["rank"], r["candidate"], f"{r['score_final']:.3f}", f"{r['score_sem']:.3f}",
                   f"{r['score_geo']:.3f}", r["contacts"], r["outcome"], badge(r["failure_type"])]
                  for r in case.candidate_rows()], raw_columns=(7,))
    parts = [f'<h2 id="case-{i}">{i + 1}. {esc(case.session_id)} {badge(case.failure_type)}</h2>',
             f"<table>{fact_rows}</table>"]
    for title, key in (("Views with SAM masks (m_v* outlined red, corrections green)", "views"),
                       ("Target points P_target (magenta)", "target"),
                       ("Top grasps (MuJoCo render; green = rank 1, blue = 2, amber = 3)", "grasps"),
                       ("Rollouts", "rollouts")):
        if figs.get(key):
            parts.append(f"<h3>{esc(title)}</h3><div class='figs'>{''.join(figs[key])}</div>")
    history = case.correction_history()
    if history:
        parts.append("<h3>Corrections by hand (g*'s verdict as run, before → after)</h3>" + table(
            ["annotation", "time", "view", "what", "reason", "before", "after"],
            [[h["file"], h["time"], h["view"], h["what"], h["reason"] or "(none given)",
              verdict_cell(h["before"]), verdict_cell(h["after"])] for h in history], raw_columns=(5, 6)))
    for note in figs.get("notes", []):
        parts.append(f"<p class='muted'>{esc(note)}</p>")
    parts.append(f"<h3>Top candidates</h3>{cand}")
    return "\n".join(parts)


def verdict_cell(v: dict | None) -> str:
    """"g* 4: held, on the handle" with its failure-type badge; "—" for a verdict not recorded."""
    if not v:
        return "<span class='muted'>not recorded</span>"
    best = "no g*" if v.get("best") is None else f"g* {esc(v['best'])}"
    return f"{best}: {esc(v.get('words') or '')} {badge(v.get('failure_type') or 'unjudged')}"


def verdict_line(v: dict | None) -> str:
    """The same as plain text (the PDF)."""
    if not v:
        return "not recorded"
    return ("no g*" if v.get("best") is None else f"g* {v['best']}") + f": {v.get('words')} ({v.get('failure_type')})"


def _grounding_text(g: dict) -> str:
    if g.get("ok") is None:
        return str(g.get("reason") or "no ground truth")
    text = "on the asked-for part" if g["ok"] else f"miss: {g.get('reason')}"
    if "precision" in g:
        text += f" (precision {g['precision']:.2f}, recall {g.get('recall', 0):.2f}, IoU {g.get('iou', 0):.2f})"
    return text


def document(title: str, cases, sections: list[str], problems: list[str]) -> str:
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    left_out = ("<h3>Left out</h3><ul>" + "".join(f"<li>{esc(p)}</li>" for p in problems) + "</ul>") if problems else ""
    return "\n".join([
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{esc(title)}</title><style>{CSS}</style></head><body>",
        f"<h1>{esc(title)}</h1>",
        f"<p class='muted'>{len(cases)} case(s), written {esc(stamp)} by ovgrasp-studio. Self-contained: "
        "every image is embedded.</p>",
        "<h3>Failure types by category</h3>", summary_table(cases) if cases else "<p>no cases</p>",
        "<h3>Cases</h3>", case_index(cases) if cases else "", left_out,
        *sections, "</body></html>"])
