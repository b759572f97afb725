"""The session store: the source of truth for every stage of a run."""

from ovgrasp_studio.session.ids import new_session_id, validate_session_id
from ovgrasp_studio.session.store import Session, SessionBusyError, SessionStore, SessionSummary

__all__ = ["Session", "SessionBusyError", "SessionStore", "SessionSummary", "new_session_id", "validate_session_id"]
