"""The same report as a PDF through matplotlib's PdfPages (no system libraries needed).

The page is laid out as a flow, top to bottom on A4 with 0.6 in margins: the title, the summary
of failure types by category and the index, then each case (its facts, the views with masks,
P_target, the top-grasp renders, the rollouts, the corrections by hand). A block that does not
fit starts a new page, so no page is left empty and nothing runs off one; captions are wrapped
to the width of their picture, never cut. Type is 8 pt at the smallest (captions), 9 pt for
text. Text is drawn with ``parse_math=False`` so a "$" in an instruction stays a dollar sign, and
every value from a session is drawn escaped (escape.for_terminal, ``t`` below): a newline cannot
add a line, a control character or U+202E shows as its escape.
tests/test_report.py renders the pages to PNG (poppler's pdftoppm) and checks all of this.
"""

from __future__ import annotations

import io
import textwrap

import matplotlib

matplotlib.use("Agg", force=False)
from matplotlib.backends.backend_pdf import PdfPages  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ovgrasp_studio.escape import for_terminal as t  # noqa: E402
from ovgrasp_studio.report.page import FAILURE_TYPES, verdict_line  # noqa: E402

A4 = (8.27, 11.69)         # inches
MARGIN = 0.6
GAP = 0.12                 # between pictures, and below a block
TEXT_PT, CAPTION_PT, HEADING_PT, TITLE_PT = 9.0, 8.0, 11.0, 15.0
LINE = 1.3                 # line height, in font sizes
CHAR_EM = 0.6              # a wide average character of DejaVu Sans, in font sizes (wrapping errs short)
# pictures per row, by kind: two rollouts side by side keep their 12 px labels at 8 pt
PER_ROW = {"views": 3, "target": 3, "grasps": 2, "rollouts": 2}
TITLES = {"views": "Views with SAM masks (m_v* outlined red, corrections green)",
          "target": "Target points P_target (magenta)",
          "grasps": "Top grasps (MuJoCo render; green = rank 1, blue = 2, amber = 3)", "rollouts": "Rollouts"}


def wrap(text: str, width_in: float, size_pt: float, mono: bool = False) -> list[str]:
    """``text`` wrapped to lines that fit ``width_in`` at ``size_pt`` (each paragraph apart)."""
    chars = max(8, int(width_in * 72 / (size_pt * (0.61 if mono else CHAR_EM))))
    lines = []
    for paragraph in str(text).split("\n"):
        lines += textwrap.wrap(paragraph, chars, break_long_words=True, break_on_hyphens=False) or [""]
    return lines


class Flow:
    """Blocks placed top to bottom on A4 pages; a block that does not fit goes to a new page."""

    def __init__(self, pdf: PdfPages):
        self.pdf = pdf
        self.fig = None
        self.y = 0.0                          # inches from the top of the page
        self.width = A4[0] - 2 * MARGIN

    def _page(self) -> None:
        self.close()
        self.fig = Figure(figsize=A4)
        self.y = MARGIN

    def room(self, height: float) -> None:
        """Start a new page unless ``height`` inches still fit on this one."""
        if self.fig is None or (self.y + height > A4[1] - MARGIN and self.y > MARGIN):
            self._page()

    def text(self, text: str, size: float = TEXT_PT, *, mono: bool = False, weight: str = "normal",
             color: str = "#1f2328", keep: float = 0.0) -> None:
        """Wrapped text; ``keep``: inches that must fit below it on the same page (a heading
        stays with what follows)."""
        lines = wrap(text, self.width, size, mono)
        step = size * LINE / 72
        self.room(min(len(lines), 3) * step + keep)
        for line in lines:
            self.room(step)
            self.fig.text(MARGIN / A4[0], 1 - self.y / A4[1], line, parse_math=False, va="top", fontsize=size,
                          family="monospace" if mono else "sans-serif", weight=weight, color=color)
            self.y += step
        self.y += GAP / 2

    def pictures(self, items: list[tuple], per_row: int, heading: str | None = None) -> None:
        """Images with their captions below, ``per_row`` side by side, rows kept whole; the
        ``heading`` stays on the page of the first row."""
        cell = (self.width - (per_row - 1) * GAP) / per_row
        for start in range(0, len(items), per_row):
            row = items[start:start + per_row]
            heights = [cell * image.shape[0] / image.shape[1] for image, _ in row]
            captions = [wrap(t(caption), cell, CAPTION_PT) for _, caption in row]   # captions name session values
            caption_h = max(len(c) for c in captions) * CAPTION_PT * LINE / 72
            if heading is not None and start == 0:
                self.text(heading, TEXT_PT, weight="bold", keep=max(heights) + caption_h + GAP)
            self.room(max(heights) + caption_h + GAP)
            for j, ((image, _), h, lines) in enumerate(zip(row, heights, captions)):
                x = MARGIN + j * (cell + GAP)
                ax = self.fig.add_axes([x / A4[0], 1 - (self.y + h) / A4[1], cell / A4[0], h / A4[1]])
                ax.imshow(image, interpolation="none")        # embedded as drawn: the reader scales it
                ax.set_axis_off()
                self.fig.text(x / A4[0], 1 - (self.y + h + 0.04) / A4[1], "\n".join(lines), parse_math=False,
                              va="top", fontsize=CAPTION_PT, color="#57606a", linespacing=LINE)
            self.y += max(heights) + caption_h + GAP + 0.04

    def close(self) -> None:
        if self.fig is not None:
            self.pdf.savefig(self.fig)
            self.fig = None


def summary_lines(cases) -> list[str]:
    categories = sorted({c.category for c in cases})
    types = [k for k in FAILURE_TYPES if any(c.failure_type == k for c in cases)]
    lines = ["failure type".ljust(16) + "".join(t(c)[:10].rjust(11) for c in categories) + "total".rjust(8)]
    for kind in types:
        counts = [sum(1 for c in cases if c.failure_type == kind and c.category == cat) for cat in categories]
        lines.append(kind.ljust(16) + "".join(str(n).rjust(11) for n in counts) + str(sum(counts)).rjust(8))
    lines.append("total".ljust(16) + "".join(str(sum(1 for c in cases if c.category == cat)).rjust(11)
                                              for cat in categories) + str(len(cases)).rjust(8))
    return lines


def case_facts(i: int, case) -> list[str]:
    p, v = case.params, case.verdict
    best = v.get("best")
    o = case.outcome(best) if best is not None else None
    return [f"instruction: {t(case.instruction)}",
            f"object: {t(case.object_name)} ({t(case.category)});  target part: {t(case.target.get('part') or '(whole)')}",
            f"tau_s {p.tau_s:g}, delta {p.delta:g} m, r_grip {p.r_grip:g} m, w_sem {p.w_sem:g}",
            f"P_target: {case.ranking.target_size} points;  g*: " + ("none" if best is None else f"candidate {best}"),
            "outcome: " + t(case.outcome_words(None) + (f" ({o['detail']})" if o and o.get("detail") else ""))]


def write_case(flow: Flow, i: int, case, figs: dict) -> None:
    flow.room(2.5)                                   # a case starts with room for its facts and a picture row
    flow.text(f"{i + 1}. {t(case.session_id)} — {t(case.failure_type)}", HEADING_PT, weight="bold", keep=1.0)
    flow.text("\n".join(case_facts(i, case)))
    for key in ("views", "target", "grasps", "rollouts"):
        images = figs.get(key) or []
        if images:
            flow.pictures(images[:6], PER_ROW[key], heading=TITLES[key])
    history = case.correction_history()
    if history:
        flow.text("Corrections by hand (g*'s verdict as run, before → after)", TEXT_PT, weight="bold", keep=0.5)
        for h in history:
            flow.text(f"{t(h['file'])} ({t(h['time'])}), view {t(h['view'])}: {t(h['what'])}; reason: "
                      f"{t(h['reason'] or '(none given)')}\n"
                      f"    {verdict_line(h['before'])}  →  {verdict_line(h['after'])}")
    for note in figs.get("notes", []):
        flow.text(t(note), CAPTION_PT, color="#57606a")


def pdf_bytes(title: str, cases, figs: list[dict], problems: list[str]) -> bytes:
    buf = io.BytesIO()
    with PdfPages(buf, metadata={"Title": t(title), "Creator": "ovgrasp-studio"}) as pdf:
        flow = Flow(pdf)
        flow.text(t(title), TITLE_PT, weight="bold")
        if len(cases) > 1:                            # one case needs no summary of itself
            flow.text("Failure types by category", HEADING_PT, weight="bold", keep=0.5)
            flow.text("\n".join(summary_lines(cases)), TEXT_PT, mono=True)
            flow.text("Cases", HEADING_PT, weight="bold", keep=0.5)
            flow.text("\n".join(f"{i + 1:>3}. {t(c.session_id)}  {t(c.failure_type)}  {t(c.instruction)}"
                                for i, c in enumerate(cases)), CAPTION_PT)
        if problems:
            flow.text("Left out:\n" + "\n".join(t(p) for p in problems), CAPTION_PT, color="#cf222e")
        for i, (case, f) in enumerate(zip(cases, figs)):
            write_case(flow, i, case, f)
        flow.close()
    return buf.getvalue()
