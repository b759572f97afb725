"""Finished sessions loaded once for instant what-ifs: the studio's and the benchmark's engine.

    live = LiveSession.load("20261214-...-mug-003-ab12cd")
    ranking = live.rank(tau_s=0.4, w_sem=0.7)        # Eq. (4)-(9) from caches, ~1 ms
    verdict = live.verdict(ranking)                  # g*'s cached MuJoCo outcome and failure type

Nothing here re-samples, re-segments or re-simulates: every input was stored by the run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.pipeline import evaluation
from ovgrasp_studio.pipeline.graph import RunContext
from ovgrasp_studio.pipeline.models import default_models
from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.pipeline.source import Source
from ovgrasp_studio.ranking import Ranking, RankingParams
from ovgrasp_studio.session import Session, SessionStore


class LiveSession:
    def __init__(self, session: Session):
        if session.status != "complete":
            from ovgrasp_studio.errors import OvgraspError

            raise OvgraspError(f"session {session.id} is {session.status}, not complete",
                               hint=f"finish it first: ovgrasp-studio run --resume {session.id}")
        self.session = session
        self.params = PipelineParams.of_session(session.manifest)
        self.source = Source.from_inputs(session.manifest["inputs"])
        self.ctx = RunContext(session=session, params=self.params, inputs=session.manifest["inputs"],
                              models=default_models(), source=self.source, progress=False)
        self.files = self.ctx.files               # the session's stage files, read once and kept
        # Load everything a what-if needs now, so each later call does no I/O.
        f = self.files
        f.cloud(), f.target(), f.poses(), f.kept(), f.q_geo(), f.contacts(), evaluation.ranking_inputs(self.ctx)
        self.outcomes = evaluation.load_outcomes(self.ctx)
        self.alignment = evaluation.alignment(self.ctx)       # per-candidate semantic check (or None)
        self._grounding: dict[float, dict] = {}

    @classmethod
    def load(cls, session_id: str, store_root=None) -> "LiveSession":
        return cls(SessionStore(store_root).open(session_id))

    @property
    def id(self) -> str:
        return self.session.id

    @property
    def target_part(self) -> str | None:
        return self.files.target()["part"]

    def ranking_inputs(self):
        """(cache, Score_geo, S(p)) of the session, built once (evaluation.ranking_inputs)."""
        return evaluation.ranking_inputs(self.ctx)

    def ranking_params(self, **changes) -> RankingParams:
        return self.params.with_ranking(**changes).ranking

    def rank(self, params: RankingParams | None = None, **changes) -> Ranking:
        params = params or self.ranking_params(**changes)
        cache, geo, scores = self.ranking_inputs()
        return evaluation.rank_session(self.ctx, params, cache, geo, scores)

    def grounding(self, tau_s: float) -> dict:
        """Grounding against the ground-truth part; memoised per distinct P_target."""
        cache = self.ranking_inputs()[0]
        level = int(np.searchsorted(cache.levels, tau_s, side="right"))
        if level not in self._grounding:
            self._grounding[level] = evaluation.grounding_check(self.ctx, tau_s) if self.source.has_ground_truth \
                else {"ok": None, "reason": "sensor cloud: no ground truth"}
        return self._grounding[level]

    def verdict(self, ranking: Ranking) -> dict:
        best = ranking.best
        grounding = self.grounding(ranking.params.tau_s)
        if best is None:
            return {"best": None, "failure_type": "grounding_miss", "success": False, "semantic_ok": False,
                    "reason": ranking.failure, "grounding": grounding}
        return {"best": best} | evaluation.best_verdict(self.ctx, best, bool(grounding["ok"])) | {"grounding": grounding}

    def failure_type(self, k: int | None, grounding_ok: bool) -> str:
        """Candidate k's failure type from the cached outcomes ("unjudged" without them)."""
        return evaluation.candidate_failure_type(self.ctx, k, grounding_ok)

    def outcome_words(self, k: int) -> str:
        """Candidate k's cached outcome in the studio's words (pipeline/wording.py): a hold off
        the asked part never reads "success"."""
        from ovgrasp_studio.pipeline.wording import outcome_words

        outcome = self.outcomes[k] if self.outcomes else None
        semantic_ok = bool(self.alignment["semantic_ok"][k]) if self.alignment is not None else None
        return outcome_words(outcome, semantic_ok, self.target_part)


@dataclass(frozen=True)
class BatchMetrics:
    """The paper's Sec. IV-B metrics over sessions: GSR, SAR on physically successful grasps, H-Mean."""

    n: int
    gsr: float
    sar: float
    hmean: float
    failure_types: dict

    @classmethod
    def from_verdicts(cls, verdicts: list[dict]) -> "BatchMetrics":
        n = len(verdicts)
        held = [v for v in verdicts if v["success"]]
        gsr = len(held) / n if n else 0.0
        sar = sum(1 for v in held if v["semantic_ok"]) / len(held) if held else 0.0
        hmean = 2 * gsr * sar / (gsr + sar) if gsr + sar > 0 else 0.0
        types: dict[str, int] = {}
        for v in verdicts:
            types[v["failure_type"]] = types.get(v["failure_type"], 0) + 1
        return cls(n=n, gsr=gsr, sar=sar, hmean=hmean, failure_types=types)

    def to_dict(self) -> dict:
        return {"n": self.n, "gsr": self.gsr, "sar": self.sar, "hmean": self.hmean, "failure_types": self.failure_types}


def batch_whatif(sessions: list[LiveSession], **changes) -> tuple[BatchMetrics, list[dict]]:
    verdicts = [s.verdict(s.rank(**changes)) for s in sessions]
    return BatchMetrics.from_verdicts(verdicts), verdicts
