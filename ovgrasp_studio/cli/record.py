"""`ovgrasp-studio record SESSION`: (re)write a session's Rerun recording from its stage files."""

from __future__ import annotations

from ovgrasp_studio.cli.common import add_command, add_store, emit


def cmd_record(args) -> None:
    from ovgrasp_studio.escape import for_terminal
    from ovgrasp_studio.recording import write_recording

    notes: list = []
    path = write_recording(args.session, store_root=args.store, notes=notes)
    lines = [f"{getattr(n, 'level', 'NOTE')}: {getattr(n, 'text', n)}" for n in notes]
    payload = {"session": args.session, "recording": str(path), "bytes": path.stat().st_size, "notes": lines}
    text = f"recording {for_terminal(path)} ({path.stat().st_size / 1e6:.1f} MB)"
    if lines:                                   # notes quote the session's files: escaped for the terminal
        text += "\n" + "\n".join(f"  {for_terminal(line)}" for line in lines)
    emit(args, payload, text)


def register(sub) -> None:
    p = add_command(sub, "record", cmd_record, "(re)write a session's Rerun recording from its stage files")
    p.add_argument("session")
    add_store(p)
