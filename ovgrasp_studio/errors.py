"""One error type that tells the user what was wrong and how to fix it."""

from __future__ import annotations


class OvgraspError(Exception):
    """An error caused by input or setup, shown to users without a traceback.

    ``hint`` says what to do about it; the CLI prints ``error: <message>`` then
    ``hint: <hint>`` and exits with status 2.
    """

    def __init__(self, message: str, hint: str | None = None):
        super().__init__(message)
        self.message = message
        self.hint = hint

    def __str__(self) -> str:
        return self.message if not self.hint else f"{self.message} (hint: {self.hint})"


class InvalidInputError(OvgraspError):
    """Data handed to the library is malformed: wrong shape, NaN, empty, out of range."""


class NotFoundError(OvgraspError):
    """A named thing (object, session, file, model weights) does not exist."""
