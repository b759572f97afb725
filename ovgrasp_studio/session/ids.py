"""Session ids: readable, sortable by creation time, and safe as a folder name."""

from __future__ import annotations

import re
import secrets
import time

from ovgrasp_studio.errors import InvalidInputError

_VALID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")
_SLUG = re.compile(r"[^a-z0-9]+")


def validate_session_id(session_id: str) -> str:
    """Return the id unchanged, or raise if it could escape the store (``..``, ``/``, ...)."""
    if not isinstance(session_id, str) or not _VALID.match(session_id) or ".." in session_id:
        raise InvalidInputError(
            f"invalid session id {session_id!r}",
            hint="ids are letters, digits, '-', '_' and '.', start with a letter or digit, "
            "and never contain '..'; `ovgrasp-studio sessions list` shows the existing ones",
        )
    return session_id


def new_session_id(label: str = "session", now: float | None = None) -> str:
    """``20261214-203000-mug-003-1a2b3c``: time first so folders sort by creation."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(now if now is not None else time.time()))
    slug = _SLUG.sub("-", label.lower()).strip("-")[:40] or "session"
    return f"{stamp}-{slug}-{secrets.token_hex(3)}"
