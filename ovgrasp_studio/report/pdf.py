"""The same report as a PDF through matplotlib's PdfPages (no system libraries needed).

One page of summary (failure types by category), then one page per case: the facts, the
views with masks, P_target, the top-grasp renders and the rollouts. Text is drawn with
``parse_math=False`` so a "$" in an instruction stays a dollar sign, and every value from a
session is drawn escaped (escape.for_terminal): a newline cannot add a line, a control
character or U+202E shows as its escape.
"""

from __future__ import annotations

import io
import textwrap

import matplotlib

matplotlib.use("Agg", force=False)
from matplotlib.backends.backend_pdf import PdfPages  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ovgrasp_studio.escape import for_terminal as t  # noqa: E402
from ovgrasp_studio.report.page import FAILURE_TYPES  # noqa: E402

A4 = (8.27, 11.69)


def _text(fig, x, y, s, **kw):
    fig.text(x, y, s, parse_math=False, va="top", **kw)


def summary_page(title: str, cases, problems) -> Figure:
    fig = Figure(figsize=A4)
    _text(fig, 0.06, 0.96, t(title), fontsize=15, weight="bold")
    categories = sorted({c.category for c in cases})
    types = [t for t in FAILURE_TYPES if any(c.failure_type == t for c in cases)]
    lines = ["failure type".ljust(16) + "".join(t(c)[:10].rjust(11) for c in categories) + "total".rjust(8)]
    for kind in types:
        counts = [sum(1 for c in cases if c.failure_type == kind and c.category == cat) for cat in categories]
        lines.append(kind.ljust(16) + "".join(str(n).rjust(11) for n in counts) + str(sum(counts)).rjust(8))
    lines.append("total".ljust(16) + "".join(str(sum(1 for c in cases if c.category == cat)).rjust(11)
                                              for cat in categories) + str(len(cases)).rjust(8))
    _text(fig, 0.06, 0.90, "\n".join(lines), family="monospace", fontsize=8)
    y = 0.88 - 0.02 * len(lines)
    index = [f"{i + 1:>3}. {t(c.session_id)}  {t(c.failure_type)}  {t(c.instruction)[:60]}"
             for i, c in enumerate(cases[:60])]
    _text(fig, 0.06, y, "\n".join(index), family="monospace", fontsize=7)
    if problems:
        _text(fig, 0.06, 0.08, "left out:\n" + "\n".join(t(p)[:110] for p in problems[:8]), fontsize=7,
              color="#cf222e")
    return fig


def case_page(i: int, case, figs: dict) -> Figure:
    fig = Figure(figsize=A4)
    p, v = case.params, case.verdict
    best = v.get("best")
    o = case.outcome(best) if best is not None else None
    facts = [f"{i + 1}. {t(case.session_id)} — {t(case.failure_type)}",
             f"instruction: {t(case.instruction)}",
             f"object: {t(case.object_name)} ({t(case.category)});  "
             f"target part: {t(case.target.get('part') or '(whole)')}",
             f"tau_s {p.tau_s:g}, delta {p.delta:g} m, r_grip {p.r_grip:g} m, w_sem {p.w_sem:g}",
             f"P_target: {case.ranking.target_size} points;  g*: " + ("none" if best is None else f"candidate {best}"),
             "outcome: " + t(case.outcome_words(None) + (f" ({o['detail']})" if o and o.get("detail") else ""))]
    wrapped = "\n".join(textwrap.fill(f, 100) for f in facts)
    _text(fig, 0.05, 0.97, wrapped, fontsize=8.5)
    rows = [("views", figs.get("views", [])[:6], 3), ("target", figs.get("target", []), 1),
            ("grasps", figs.get("grasps", []), 2), ("rollouts", figs.get("rollouts", [])[:3], 3)]
    y_top, height = 0.80, 0.18
    for name, images, per_row in rows:
        if not images:
            continue
        lines = (len(images) + per_row - 1) // per_row
        for j, (image, caption) in enumerate(images):
            r, c = divmod(j, per_row)
            w = 0.9 / per_row
            h = height / max(lines, 1) if name == "views" else height
            ax = fig.add_axes([0.05 + c * w, y_top - (r + 1) * h, w * 0.95, h * 0.9])
            ax.imshow(image)
            ax.set_axis_off()
            ax.set_title(t(caption)[:70], fontsize=5.5, parse_math=False)
        y_top -= height + 0.015
    return fig


def pdf_bytes(title: str, cases, figs: list[dict], problems: list[str]) -> bytes:
    buf = io.BytesIO()
    with PdfPages(buf, metadata={"Title": title, "Creator": "ovgrasp-studio"}) as pdf:
        pdf.savefig(summary_page(title, cases, problems))
        for i, (case, f) in enumerate(zip(cases, figs)):
            pdf.savefig(case_page(i, case, f))
    return buf.getvalue()
