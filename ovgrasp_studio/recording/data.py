"""Which of a session's stages a recording can show, and a note for everything it cannot.

The session is the source of truth: every logger asks ``ready(stage, files)`` before it
reads, and a stage that was skipped, failed, interrupted or never ran is left out of the
recording with one note saying why (the notes become the recording's text log). The reads
themselves go through the pipeline's stage-file layer (``data.files``: pipeline/files), the
same typed and cached readers every stage uses.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ovgrasp_studio.pipeline.files import StageFiles
from ovgrasp_studio.session import Session


@dataclass(frozen=True)
class Note:
    level: str      # "INFO" | "WARN" | "ERROR" (rr.TextLog levels)
    text: str


@dataclass
class SessionData:
    session: Session
    notes: list[Note] = field(default_factory=list)
    _noted: set = field(default_factory=set)
    _cache: dict = field(default_factory=dict)      # what the loggers derive (radius, object model)
    files: StageFiles | None = None

    def __post_init__(self):
        if self.files is None:
            self.files = StageFiles(self.session)

    @property
    def manifest(self) -> dict:
        return self.session.manifest

    @property
    def params(self) -> dict:
        return self.manifest["params"]

    @property
    def inputs(self) -> dict:
        return self.manifest["inputs"]

    def note(self, level: str, text: str) -> None:
        if text not in self._noted:
            self._noted.add(text)
            self.notes.append(Note(level, text))

    def ready(self, stage: str, *files: str, what: str = "") -> bool:
        """True when ``stage`` completed and holds ``files``; otherwise note why not."""
        record = self.manifest["stages"].get(stage)
        status = self.session.stage_status(stage)
        missing = [f for f in files if not self.session.has(stage, f)]
        if status == "complete" and not missing:
            return True
        shown = f" ({what})" if what else ""
        if status is None:
            reason = "never ran" + (" (the run was interrupted or failed before it)"
                                    if self.session.status != "complete" else "")
        elif status == "skipped":
            reason = "skipped: " + str((record.get("summary") or {}).get("reason", "not applicable"))
        elif status == "failed":
            reason = f"failed: {record.get('error')}"
        elif status == "running":
            reason = "was interrupted while running" if self.session.status == "interrupted" else "is still running"
        else:
            reason = f"is missing {', '.join(missing)}"
        self.note("WARN" if status in (None, "failed", "running") else "INFO",
                  f"stage {stage!r} {reason}; not in this recording{shown}")
        return False

    def cached(self, key: str, load):
        if key not in self._cache:
            self._cache[key] = load()
        return self._cache[key]

    def variants(self) -> dict[str, dict]:
        return dict(self.manifest.get("variants") or {})
