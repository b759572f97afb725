"""Failure-case reports: self-contained HTML (and PDF) of sessions judged at a parameter set.

    from ovgrasp_studio.report import write_report
    write_report(session_ids, "report.html", failures_only=True, pdf=True)
"""

from ovgrasp_studio.report.write import collect_cases, write_report

__all__ = ["collect_cases", "write_report"]
