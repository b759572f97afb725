"""Opening finished sessions for the studio, with a clear message instead of a traceback.

Every widget opens sessions through ``open_live``: a missing, corrupt, interrupted or still
running session becomes one ``OvgraspError`` whose message and hint the widget shows. Opening
is read-only, so nothing recorded can be lost by looking at it.
"""

from __future__ import annotations

from dataclasses import dataclass

from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.pipeline.live import LiveSession
from ovgrasp_studio.session import SessionStore


def open_live(session_id: str, store_root=None) -> LiveSession:
    """A LiveSession, or an OvgraspError that says what is wrong with the session."""
    if isinstance(session_id, LiveSession):
        return session_id
    if not isinstance(session_id, str) or not session_id.strip():
        raise InvalidInputError(f"expected a session id, got {session_id!r}",
                                hint="`ovgrasp-studio sessions list` shows the session ids")
    try:
        return LiveSession.load(session_id.strip(), store_root)
    except OvgraspError:
        raise
    except (KeyError, ValueError, TypeError, IndexError, OSError) as exc:
        # A file present but not in the documented format (hand-edited, truncated, old schema).
        raise InvalidInputError(
            f"session {session_id} is unreadable ({type(exc).__name__}: {exc})",
            hint=f"re-run it with `ovgrasp-studio run --resume {session_id}` or open another session") from None


@dataclass(frozen=True)
class Problem:
    """A session the studio could not open, and why (shown in the widget, never raised)."""

    session: str
    message: str
    hint: str | None = None

    def text(self) -> str:
        return f"{self.session}: {self.message}" + (f" (hint: {self.hint})" if self.hint else "")


def open_many(session_ids, store_root=None) -> tuple[list[LiveSession], list[Problem]]:
    """Open every session that can be opened; the rest come back as Problems."""
    loaded, problems = [], []
    for sid in session_ids:
        try:
            loaded.append(open_live(sid, store_root))
        except OvgraspError as exc:
            problems.append(Problem(str(getattr(sid, "id", sid)), exc.message, exc.hint))
    return loaded, problems


def complete_session_ids(store_root=None, kind: str = "pipeline") -> list[str]:
    """Ids of the store's complete sessions of ``kind``, oldest first (none in a store not made yet)."""
    store = SessionStore(store_root)
    if not store.root.is_dir():
        return []
    return [s.id for s in store.list() if s.status == "complete" and s.kind == kind]
