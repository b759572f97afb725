"""Text from users and from other people's files, made safe to show.

- ``for_terminal``: an instruction or object name printed raw could clear the screen (ANSI/OSC
  escapes), reorder a line (U+202E and the other bidi controls) or forge list lines (newlines);
  every character Python does not call printable is shown as its escape (``\\x1b``, ``\\u202e``).
  The same text is what a recording (Rerun's text panels, labels) and a PDF show.
- ``lines_for_terminal``: text we composed of several lines (a command's output), each line
  escaped as above and the line breaks kept; values from users are escaped before they go in,
  so a newline inside one cannot forge a line.
- ``for_html``: ``for_terminal``, then html.escape: no markup, and no control character that
  reorders or hides text in a browser either.
- ``without_local_paths``: reports are sent to others; a message that names a file says where
  it lies relative to the store (``<store>/...``), the home folder (``~/...``) or the current
  folder, and any other absolute path keeps only its last component.
"""

from __future__ import annotations

import html
import os
import re
from pathlib import Path


def for_terminal(text) -> str:
    text = "" if text is None else str(text)
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)


def lines_for_terminal(text) -> str:
    return "\n".join(for_terminal(line) for line in ("" if text is None else str(text)).split("\n"))


def for_html(text) -> str:
    return html.escape(for_terminal(text), quote=True)


_ABSOLUTE = re.compile(r"(?<![\w.~<>/-])/(?:[^\s/'\"(),:;]+/)*([^\s/'\"(),:;]+)")


def without_local_paths(text: str, store_root: str | os.PathLike | None = None) -> str:
    roots = [(store_root, "<store>"), (Path.cwd(), "."), (Path.home(), "~")]
    for root, label in roots:
        if root is not None and str(root) not in ("", "/"):
            text = text.replace(str(Path(root).resolve()), label).replace(str(root), label)
    return _ABSOLUTE.sub(lambda m: ".../" + m.group(1), text)
