"""Small HTML fragments the widgets show: tables, verdict cards, messages, an SVG curve.

Every piece of text that comes from a session or a user goes through ``esc`` (escape.for_html),
so an instruction like "<script>" shows as text, and U+202E or an ANSI escape as its escape. Fragments are plain strings: cheap to build
on every slider move, and readable by tests without a browser.
"""

from __future__ import annotations

import math

from ovgrasp_studio.escape import for_html

FAILURE_COLORS = {"success": "#1a7f37", "semantic_miss": "#9a6700", "geometric_miss": "#cf222e",
                  "grounding_miss": "#8250df", "unjudged": "#57606a"}


def esc(value) -> str:
    return for_html(value)


def num(value, digits: int = 3) -> str:
    if value is None:
        return "—"
    if isinstance(value, float) and not math.isfinite(value):
        return "−∞" if value < 0 else ("∞" if value > 0 else "NaN")
    return f"{value:.{digits}f}" if isinstance(value, float) else esc(value)


def message(kind: str, text: str, hint: str | None = None) -> str:
    """A visible status line: kind is "error", "warning" or "info"."""
    color = {"error": "#cf222e", "warning": "#9a6700", "info": "#57606a"}.get(kind, "#57606a")
    body = f"<b>{esc(kind)}:</b> {esc(text)}" + (f"<br><i>hint: {esc(hint)}</i>" if hint else "")
    return f'<div class="ovgrasp-{esc(kind)}" style="color:{color};padding:4px 0">{body}</div>'


def badge(failure_type: str) -> str:
    color = FAILURE_COLORS.get(failure_type, "#57606a")
    return (f'<span class="ovgrasp-badge" style="background:{color};color:white;border-radius:4px;'
            f'padding:1px 6px">{esc(failure_type)}</span>')


def table(header: list[str], rows: list[list], css_class: str = "ovgrasp-table", raw_columns=()) -> str:
    """An HTML table; cells are escaped unless their column index is in ``raw_columns``
    (for cells the caller built from escaped pieces, like badges)."""
    head = "".join(f"<th style='text-align:left;padding:2px 8px'>{esc(h)}</th>" for h in header)
    body = []
    for row in rows:
        cells = "".join(f"<td style='padding:1px 8px'>{cell if i in raw_columns else esc(cell)}</td>"
                        for i, cell in enumerate(row))
        body.append(f"<tr>{cells}</tr>")
    return (f'<table class="{esc(css_class)}" style="border-collapse:collapse;font-family:monospace;font-size:12px">'
            f"<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>")


def definition_list(items: list[tuple[str, str]], raw: bool = False) -> str:
    rows = "".join(f"<tr><td style='padding:1px 8px;color:#57606a'>{esc(k)}</td>"
                   f"<td style='padding:1px 8px'>{v if raw else esc(v)}</td></tr>" for k, v in items)
    return f'<table style="font-size:13px">{rows}</table>'


def curve_svg(points: list[tuple[float, float]], labels: list[str], marker: tuple[float, float] | None = None,
              *, width: int = 320, height: int = 240, x_label: str = "SAR", y_label: str = "GSR",
              title: str = "") -> str:
    """A line through (x, y) points in [0, 1]², each labelled, with an optional marker (the
    current setting). Hand-written SVG: no plotting library on the slider's hot path."""
    pad = 36
    sx = lambda x: pad + x * (width - 1.5 * pad)            # noqa: E731
    sy = lambda y: height - pad - y * (height - 1.5 * pad)  # noqa: E731
    parts = [f'<svg class="ovgrasp-curve" xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
             f'style="background:white;font-family:sans-serif;font-size:10px">']
    for t in (0.0, 0.25, 0.5, 0.75, 1.0):
        parts.append(f'<line x1="{sx(0):.1f}" y1="{sy(t):.1f}" x2="{sx(1):.1f}" y2="{sy(t):.1f}" stroke="#eee"/>')
        parts.append(f'<line x1="{sx(t):.1f}" y1="{sy(0):.1f}" x2="{sx(t):.1f}" y2="{sy(1):.1f}" stroke="#eee"/>')
        parts.append(f'<text x="{sx(t):.1f}" y="{height - pad + 12}" text-anchor="middle">{t:g}</text>')
        parts.append(f'<text x="{pad - 4}" y="{sy(t) + 3:.1f}" text-anchor="end">{t:g}</text>')
    parts.append(f'<text x="{sx(0.5):.1f}" y="{height - 6}" text-anchor="middle">{esc(x_label)}</text>')
    parts.append(f'<text x="10" y="{sy(0.5):.1f}" transform="rotate(-90 10 {sy(0.5):.1f})" '
                 f'text-anchor="middle">{esc(y_label)}</text>')
    if title:
        parts.append(f'<text x="{width / 2:.0f}" y="12" text-anchor="middle" font-weight="bold">{esc(title)}</text>')
    if points:
        path = " ".join(f"{sx(x):.1f},{sy(y):.1f}" for x, y in points)
        parts.append(f'<polyline points="{path}" fill="none" stroke="#0969da" stroke-width="1.5"/>')
        for (x, y), label in zip(points, labels):
            parts.append(f'<circle cx="{sx(x):.1f}" cy="{sy(y):.1f}" r="2.5" fill="#0969da">'
                         f"<title>{esc(label)}</title></circle>")
    if marker is not None:
        parts.append(f'<circle class="ovgrasp-marker" cx="{sx(marker[0]):.1f}" cy="{sy(marker[1]):.1f}" r="6" '
                     f'fill="none" stroke="#cf222e" stroke-width="2"/>')
    parts.append("</svg>")
    return "".join(parts)


def image_tag(png_base64: str, alt: str = "", width: int | None = None) -> str:
    size = f' width="{int(width)}"' if width else ""
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{png_base64}"{size}/>'


def reload_note(what: str = "everything recorded (corrections, variants) is read back from the session store") -> str:
    """A plain HTML output shown above a widget: it is saved with the notebook, so after a page
    reload it is still there when the widget is not ("model not found"), and says the one step back."""
    return ("<div class='ovgrasp-reload-note' style='color:#57606a;font-size:12px'>After a page reload, if the "
            "widget below says <i>model not found</i>, run this cell again (Shift+Enter): " + esc(what) + ".</div>")
