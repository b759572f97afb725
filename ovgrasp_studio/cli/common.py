"""What every verb shares: its parser entry (with --json), the store flag, the JSON-or-text
output and the process clock a user's stopwatch sees.

The text output is escaped line by line (escape.lines_for_terminal): whatever a verb forgot to
escape, no escape sequence or bidi control reaches the terminal. A verb still escapes each
value from a user or a session file itself (escape.for_terminal), so a newline in one cannot
forge a line. JSON (``--json``) is ASCII, every control character escaped by json.dumps."""

from __future__ import annotations

import json


def add_command(parent, name: str, func, help: str):
    """A verb under ``parent`` (a subparsers object) that takes --json and runs ``func(args)``."""
    p = parent.add_parser(name, help=help, description=help)
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.set_defaults(func=func)
    return p


def add_store(p) -> None:
    p.add_argument("--store", help="session store folder (default ./sessions or $OVGRASP_SESSIONS)")


def emit(args, payload: dict, text: str) -> None:
    from ovgrasp_studio.escape import lines_for_terminal

    print(json.dumps(payload, indent=2) if getattr(args, "json", False) else lines_for_terminal(text))


def add_process_times(result: dict, started_ms: float | None) -> None:
    """The user's stopwatch: interpreter start -> the run's first line (imports), and -> now (wall)."""
    from ovgrasp_studio.process_clock import age_ms

    now = age_ms()
    if started_ms is not None and now is not None:
        result["timings_ms"]["import"] = started_ms
        result["timings_ms"]["wall"] = now
