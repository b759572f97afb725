"""`ovgrasp-studio sessions list`: the session store, one escaped line per session."""

from __future__ import annotations

import sys

from ovgrasp_studio.cli.common import add_command, add_store, emit


def cmd_list(args) -> None:
    from ovgrasp_studio.escape import for_terminal as t
    from ovgrasp_studio.session import SessionStore

    rows, problems = SessionStore(args.store).listing()
    payload = {"sessions": [r.__dict__ for r in rows], "problems": [p.__dict__ for p in problems]}
    # text from session folders is the user's (or someone else's): escaped, one line per session
    text = "\n".join(f"{t(r.id)}  {t(r.kind):<12} {t(r.status):<11} {t(r.object)}  {t(r.instruction)}" for r in rows)
    for p in problems:
        print(f"left out {t(p.id)}: {t(p.reason)}", file=sys.stderr)
    emit(args, payload, text or "no sessions yet")


def register(sub) -> None:
    sessions = sub.add_parser("sessions", help="the session store").add_subparsers(dest="sessions_cmd", required=True)
    p = add_command(sessions, "list", cmd_list, "list sessions")
    add_store(p)
