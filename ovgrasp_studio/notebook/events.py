"""The studio's anywidgets send their front-end events (a click, a sort, a row opened) as custom
messages; ``EventWidget`` hands each one to the Python handlers registered with ``on_event``."""

from __future__ import annotations

import anywidget


class EventWidget(anywidget.AnyWidget):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._handlers = []
        self.on_msg(lambda _widget, content, _buffers: self.emit(content))

    def on_event(self, handler) -> None:
        self._handlers.append(handler)

    def emit(self, event: dict) -> None:
        for handler in self._handlers:
            handler(event)
