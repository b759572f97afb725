"""`ovgrasp-studio report SESSION...|RUN`: a self-contained HTML report (and a PDF beside it).

``--pdf`` is a plain switch and ``--pdf-out PATH`` names the PDF: an optional value on --pdf
used to swallow the session id that followed it (`report --pdf SESSION`)."""

from __future__ import annotations

from pathlib import Path

from ovgrasp_studio.cli.common import add_command, add_store, emit


def cmd_report(args) -> None:
    from ovgrasp_studio.report import write_report

    pdf = args.pdf_out if args.pdf_out else bool(args.pdf)
    path = write_report(args.target[0] if len(args.target) == 1 else list(args.target), args.output,
                        store_root=args.store, failures_only=args.failures, pdf=pdf)
    payload = {"report": str(path.resolve()), "bytes": path.stat().st_size}
    pdf_path = path.with_suffix(".pdf") if pdf is True else (Path(pdf) if pdf else None)
    if pdf_path is not None:
        payload["pdf"] = str(pdf_path.resolve())
    from ovgrasp_studio.escape import for_terminal as t

    emit(args, payload, f"report {t(payload['report'])} ({path.stat().st_size / 1e6:.1f} MB)"
                        + (f"\npdf    {t(payload['pdf'])}" if pdf_path is not None else ""))


def register(sub) -> None:
    p = add_command(sub, "report", cmd_report, "write a self-contained HTML (and PDF) report of sessions or a run")
    p.add_argument("target", nargs="+", help="session id(s), or a run folder / run.json with a 'sessions' list")
    p.add_argument("-o", "--output", help="report.html path (default <session>/reports/ or <store>/reports/)")
    p.add_argument("--failures", action="store_true", help="only the cases whose chosen grasp failed")
    p.add_argument("--pdf", action="store_true", help="also write a PDF beside the HTML")
    p.add_argument("--pdf-out", metavar="PATH", help="also write a PDF, at this path")
    add_store(p)
