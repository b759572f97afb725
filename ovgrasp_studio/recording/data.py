"""What a recording reads from a session, and a note for everything it cannot show.

The session is the source of truth: every logger asks ``ready(stage, files)`` before it
reads, and a stage that was skipped, failed, interrupted or never ran is left out of the
recording with one note saying why (the notes become the recording's text log).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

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
    _cache: dict = field(default_factory=dict)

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

    # --- shared reads ---------------------------------------------------------------------
    def points(self) -> np.ndarray:
        return self.cached("points", lambda: self.session.load_array("observe", "points").astype(np.float32))

    def colors(self) -> np.ndarray:
        return self.cached("colors", lambda: self.session.load_array("observe", "colors"))

    def observation(self) -> dict:
        return self.cached("observation", lambda: self.session.load_json("observe", "observation"))

    def point_scores(self) -> np.ndarray:
        return self.cached("point_scores", lambda: self.session.load_array("fuse", "point_scores").astype(np.float64))

    def poses(self) -> np.ndarray:
        return self.cached("poses", lambda: self.session.load_array("generate", "poses"))

    def target(self) -> dict | None:
        if not self.session.has("parse", "target.json"):
            return None
        return self.cached("target", lambda: self.session.load_json("parse", "target"))

    def outcomes(self) -> list[dict] | None:
        if self.session.stage_status("simulate") != "complete" or not self.session.has("simulate", "outcomes.json"):
            return None
        return self.cached("outcomes", lambda: self.session.load_json("simulate", "outcomes"))

    def n_views(self) -> int:
        if self.session.has("views", "views.npz"):
            return int(len(self.cached("views", lambda: self.session.load_npz("views", "views"))["index"]))
        return int(self.params.get("n_views", 0))

    def variants(self) -> dict[str, dict]:
        return dict(self.manifest.get("variants") or {})
