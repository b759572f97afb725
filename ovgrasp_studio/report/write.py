"""write_report: sessions (or a benchmark run) → one self-contained HTML report, and a PDF.

    write_report("20261214-...-mug-003-ab12cd", "report.html")
    write_report("runs/cat10", "failures.html", failures_only=True, pdf=True)

Each case is judged at its session's own parameters, or at ``params`` when given (a
what-if from the caches: nothing re-runs and nothing is written to the sessions). Sessions
that cannot be opened are listed at the top of the report, not fatal — unless none can.
"""

from __future__ import annotations

import time
from pathlib import Path

from ovgrasp_studio import atomic
from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.escape import without_local_paths
from ovgrasp_studio.report import build, page
from ovgrasp_studio.report.cases import TOP_GRASPS, Case, resolve_targets
from ovgrasp_studio.session import SessionStore


def html_figures(figs: dict, width: int | None = None) -> dict:
    html_figs = {k: [page.figure(im, cap, width if k == "views" else None) for im, cap in v]
                 for k, v in figs.items() if k != "notes"}
    html_figs["notes"] = figs.get("notes", [])
    return html_figs


def collect_cases(target, *, store_root=None, params=None, failures_only: bool = False,
                  top: int = TOP_GRASPS) -> tuple[list[Case], list[str]]:
    from ovgrasp_studio.pipeline.sessions import open_live

    cases, problems = [], []
    for sid in resolve_targets(target):
        try:
            case = Case.load(open_live(sid, store_root), params, top)
        except OvgraspError as exc:
            # reports are sent to others: where a file lies here is not theirs to read
            problems.append(without_local_paths(f"{sid}: {exc}", SessionStore(store_root).root))
            continue
        if failures_only and case.failure_type == "success":
            continue
        cases.append(case)
    return cases, problems


def default_path(session_ids: list[str], store_root=None) -> Path:
    """<session>/reports/report-<time>.html for one session, <store>/reports/ for several."""
    store = SessionStore(store_root)
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    folder = store.path_of(session_ids[0]) / "reports" if len(session_ids) == 1 else store.root / "reports"
    return folder / f"report-{stamp}.html"


def write_report(target, path=None, *, store_root=None, params=None, failures_only: bool = False,
                 pdf: bool | str | Path = False, title: str | None = None, top: int = TOP_GRASPS,
                 max_views: int = 6) -> Path:
    """Write the HTML report (and, with ``pdf``, a PDF beside it or at that path); returns the HTML path.

    ``target``: a session id, a list of ids, or a run folder / JSON file (report.cases).
    """
    ids = resolve_targets(target)
    if not ids:
        raise InvalidInputError("nothing to report: no session ids given", hint="pass a session id or a run")
    out = Path(path) if path is not None else default_path(ids, store_root)
    # the default lies inside the store: written there only through real folders (safepath)
    root = SessionStore(store_root).root if path is None else None
    if out.suffix.lower() not in (".html", ".htm"):
        raise InvalidInputError(f"report path {out} should end in .html", hint="e.g. -o report.html")
    cases, problems = collect_cases(ids, store_root=store_root, params=params, failures_only=failures_only, top=top)
    if not cases and problems and len(problems) == len(ids):
        raise OvgraspError(f"none of the {len(ids)} session(s) could be opened: {problems[0]}",
                           hint="check the ids with `ovgrasp-studio sessions list`")
    title = title or (f"ovgrasp-studio failure report: {len(cases)} case(s)" if failures_only
                      else f"ovgrasp-studio report: {len(cases)} case(s)")
    figs = [build.case_figures(c, max_views) for c in cases]
    sections = [page.case_section(i, c, html_figures(f)) for i, (c, f) in enumerate(zip(cases, figs))]
    atomic.write_text(out, page.document(title, cases, sections, problems), root=root)
    if pdf:
        from ovgrasp_studio.report.pdf import pdf_bytes

        pdf_path = out.with_suffix(".pdf") if pdf is True else Path(pdf)
        atomic.write_bytes(pdf_path, pdf_bytes(title, cases, figs, problems), root=root if pdf is True else None)
    return out
