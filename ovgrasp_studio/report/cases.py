"""One case = one session judged at one parameter set: what a report page and the failure
browser show about it. Loading is read-only; figures are made on demand (``CaseFigures``).

A target for a report is a session id, a list of them, or a run: a folder or JSON file whose
``sessions`` list names session ids (strings, or objects with a ``session`` key), which is how
a benchmark run lists its trials.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ovgrasp_studio.errors import InvalidInputError, NotFoundError, OvgraspError
from ovgrasp_studio.ranking import Ranking, RankingParams
from ovgrasp_studio.session.ids import validate_session_id

TOP_GRASPS = 3
RUN_FILE = "run.json"


def resolve_targets(target) -> list[str]:
    """Session ids named by ``target`` (see the module docstring)."""
    if isinstance(target, (list, tuple)):
        return [validate_session_id(str(getattr(t, "id", t))) for t in target]
    text = str(target)
    path = Path(text).expanduser()
    if path.is_dir() and (path / RUN_FILE).is_file():
        path = path / RUN_FILE
    if path.is_file():
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise InvalidInputError(f"{path} is not a readable run file ({exc})",
                                    hint='a run file is JSON with a "sessions" list of session ids') from None
        entries = record.get("sessions") if isinstance(record, dict) else record
        if not isinstance(entries, list):
            raise InvalidInputError(f"{path} has no 'sessions' list", hint='write {"sessions": ["<id>", ...]}')
        ids = [e.get("session") if isinstance(e, dict) else e for e in entries]
        if not all(isinstance(i, str) for i in ids):
            raise InvalidInputError(f"{path}: every entry of 'sessions' must be an id or have a 'session' id")
        return [validate_session_id(i) for i in ids]
    if path.exists():
        raise NotFoundError(f"{path} is a folder without {RUN_FILE}", hint="pass a session id or a run folder")
    return [validate_session_id(text)]


def chosen_masks(ctx) -> list[int | None]:
    """m_v* per view as the fuse stage recorded it (any layout StageFiles reads), else argmax s_{v,k}."""
    return chosen_of(ctx.files, ctx.params.n_views)


def chosen_of(files, n_views: int) -> list[int | None]:
    try:
        best = files.best_masks()
    except OvgraspError:
        best = None
    if best is not None:
        return best.chosen(n_views)
    return [int(np.argmax(s)) if len(s) else None for s in files.mask_scores().by_view(n_views)]


@dataclass
class Case:
    live: object                       # pipeline.live.LiveSession
    params: RankingParams
    ranking: Ranking
    verdict: dict
    top: list[int]                     # the top ranked candidates, best first
    _memo: dict = field(default_factory=dict, repr=False)

    @classmethod
    def load(cls, live, params: RankingParams | None = None, top: int = TOP_GRASPS) -> "Case":
        params = params or live.params.ranking
        ranking = live.rank(params)
        return cls(live, params, ranking, live.verdict(ranking), [int(k) for k in ranking.order[:top]])

    # --- what the page says -------------------------------------------------------------
    @property
    def session_id(self) -> str:
        return self.live.id

    @property
    def inputs(self) -> dict:
        return self.live.session.manifest["inputs"]

    @property
    def instruction(self) -> str:
        return str(self.inputs.get("instruction", ""))

    @property
    def category(self) -> str:
        return str(self.inputs.get("category") or self.inputs.get("source") or "?")

    @property
    def object_name(self) -> str:
        return str(self.inputs.get("object") or Path(str(self.inputs.get("mesh") or self.inputs.get("points") or "?")).name)

    @property
    def target(self) -> dict:
        return self.live.files.target()

    @property
    def failure_type(self) -> str:
        return self.verdict["failure_type"]

    def outcome(self, k: int) -> dict | None:
        outcomes = self.live.outcomes
        return outcomes[k] if outcomes else None

    def outcome_words(self, k: int | None) -> str:
        """Candidate k's outcome (g*'s verdict when k is None) in the studio's words: a hold off
        the asked part reads so, never "success" (pipeline/wording.py)."""
        from ovgrasp_studio.pipeline.wording import verdict_words

        return verdict_words(self.verdict, self.live.target_part) if k is None else self.live.outcome_words(k)

    def candidate_rows(self) -> list[dict]:
        r = self.ranking
        grounding_ok = bool(self.verdict.get("grounding", {}).get("ok"))
        rows = []
        for rank, k in enumerate(self.top):
            o = self.outcome(k)
            rows.append({"rank": rank + 1, "candidate": k, "score_final": float(r.score_final[k]),
                         "score_sem": float(r.score_sem[k]), "score_geo": float(r.score_geo[k]),
                         "contacts": int(r.contact_count[k]), "outcome": self.live.outcome_words(k),
                         "detail": (o or {}).get("detail"),
                         "failure_type": self.live.failure_type(k, grounding_ok)})
        return rows

    def correction_history(self) -> list[dict]:
        """Every mask correction of the session, oldest first: when, which view, what it did, the
        reason given, and g*'s verdict (as run) before → after it. "before" was kept with the
        correction; "after" is the next correction's "before", or for the last one the verdict now."""
        from ovgrasp_studio.pipeline.wording import verdict_words

        notes = self.live.files.correction_notes()
        if not notes:
            return []
        now = self.live.verdict(self.live.rank())
        current = {"best": now.get("best"), "failure_type": now["failure_type"],
                   "words": verdict_words(now, self.live.target_part)}
        out = []
        for i, note in enumerate(notes):
            d = note["data"]
            what = ("not visible in this view" if d.get("not_visible") else "back to m_v*" if d.get("revert")
                    else f"mask of {d.get('mask_pixels', '?')} px")
            if d.get("revert_of"):
                what += f" (reverts {d['revert_of']})"
            if d.get("background_confirmed"):
                what += f"; kept despite: {d['background_confirmed']}"
            after = notes[i + 1]["data"].get("before") if i + 1 < len(notes) else current
            out.append({"file": note.get("file"), "time": note.get("time"), "view": d.get("view"), "what": what,
                        "reason": note.get("reason") or "", "before": d.get("before"), "after": after})
        return out

    # --- what the figures read ----------------------------------------------------------
    def _get(self, key, load):
        if key not in self._memo:
            self._memo[key] = load()
        return self._memo[key]

    def views(self) -> list:
        return self.live.files.views()

    def masks(self) -> list:
        return self.live.files.all_masks(self.live.params.n_views)

    def chosen(self) -> list[int | None]:
        return self._get("chosen", lambda: chosen_masks(self.live.ctx))

    def corrections(self) -> dict:
        return self.live.files.correction_masks()

    def points(self) -> np.ndarray:
        return self.live.files.cloud().points

    def point_scores(self) -> np.ndarray:
        return self.live.ranking_inputs()[2]

    def poses(self) -> np.ndarray:
        return self.live.files.poses()

    def object_model(self):
        return self._get("object", lambda: self.live.source.object_model(self.live.session.path))

    def object_pose(self) -> np.ndarray:
        return self.live.files.object_pose()

    def rollout(self, k: int) -> dict | None:
        return self.live.files.rollout(k)
