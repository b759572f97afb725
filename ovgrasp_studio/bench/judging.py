"""Benchmark v2's judge: each held grasp measured against the part the trial ASKED for.

The session's own check (pipeline/evaluation.alignment) measures against the part the parser
read, which is right for a user but not for a benchmark: a held-out word ("the helve") passes
through the parser verbatim and names no labelled part, and a misread instruction would be
judged against its own misreading. The trial record keeps the asked part (Trial.part, which
the method never sees), and this module measures every candidate's finger contacts to that
part's mesh surface (pipeline/alignment.PartAlignment), so:

- ``strict``: both finger contacts within bench.stats.STRICT_M (5 mm) of the asked part;
- ``paper``: both within 2 cm (Sec. IV-B's delta);
- a whole-object ask (part None) is aligned whenever the grasp holds;
- the chance rate of a row: the share of the session's MuJoCo-held candidates (every candidate
  is judged) that pass each rule, i.e. what a uniformly random held grasp of the same pool scores.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.bench.stats import PAPER_M, STRICT_M
from ovgrasp_studio.pipeline.evaluation import GROUNDING_MIN_PRECISION

RULES = {"strict": STRICT_M, "paper": PAPER_M}


@dataclass(frozen=True)
class AskJudge:
    """Per candidate of one session: held in MuJoCo, and aligned with the asked part by each rule."""

    part: str | None
    held: np.ndarray                       # (K,) bool
    aligned: dict[str, np.ndarray]         # rule -> (K,) bool (held or not)
    grounding_precision: float | None      # share of P_target on the asked part (None: nothing to measure)
    meant_object: str | None = None        # a scene's asked object (clutter trials), by the ground truth
    wrong_object: bool = False             # the method picked another object of the scene

    @classmethod
    def of(cls, live, part: str | None, meant: dict | None = None) -> "AskJudge":
        """Every candidate of a finished session (``live``: pipeline.live.LiveSession)."""
        return cls.of_outcomes(live.ctx, live.outcomes or [], part, live.ranking_params().tau_s, meant)

    @classmethod
    def of_outcomes(cls, ctx, outcomes: list[dict], part: str | None, tau_s: float,
                    meant: dict | None = None) -> "AskJudge":
        """The given outcomes (all K candidates, or g*'s alone) of the session behind ``ctx``.
        ``meant``: a scene trial's ask, {"category", "relation"} (Trial.meant): a grasp on any
        other object than the one it means is aligned by no rule."""
        from ovgrasp_studio.pipeline.alignment import PartAlignment
        from ovgrasp_studio.pipeline.evaluation import _object, meant_index

        held = np.array([bool(o["success"]) for o in outcomes], bool)
        meant_name, wrong = None, False
        if meant is not None:
            index = meant_index(ctx, meant["category"], meant.get("relation"))
            names = ctx.files.observation().get("object_names") or []
            meant_name = names[index] if index is not None else None
            wrong = index is None or index != ctx.files.judged_object()
        if wrong:
            aligned = {rule: np.zeros(len(held), bool) for rule in RULES}
        elif part is None:
            aligned = {rule: held.copy() for rule in RULES}
        else:
            dist = PartAlignment(_object(ctx), part).distances(outcomes)
            finite = np.all(np.isfinite(dist), axis=1)          # both fingers touched, positions stored
            aligned = {rule: finite & np.all(np.nan_to_num(dist, nan=np.inf) <= m, axis=1)
                       for rule, m in RULES.items()}
        return cls(part=part, held=held, aligned=aligned, grounding_precision=None if wrong else
                   _grounding_precision(ctx, part, tau_s), meant_object=meant_name, wrong_object=wrong)

    @staticmethod
    def no_grasp(mode: str | None = None) -> dict:
        return {"best": None, "success": False, "strict": False, "paper": False, "failure_type": "no_grasp",
                "mode": mode}

    def verdict(self, best: int | None, mode: str | None = None) -> dict:
        """g*'s outcome by both rules and its failure type (v2 taxonomy, below)."""
        if best is None:
            return self.no_grasp(mode)
        held = bool(self.held[best]) if len(self.held) else False
        strict = held and bool(self.aligned["strict"][best])
        paper = held and bool(self.aligned["paper"][best])
        out = {"best": int(best), "success": held, "strict": strict, "paper": paper, "mode": mode,
               "failure_type": self.failure_type(held, strict)}
        if self.meant_object is not None or self.wrong_object:
            out |= {"meant_object": self.meant_object, "wrong_object": self.wrong_object}
        return out

    def failure_type(self, held: bool, strict: bool) -> str:
        """success | wrong_object (a scene trial: the grasp is on another object than the asked one,
        held or not) | geometric_miss (not held) | grounding_miss (held off the part, P_target mostly
        off it too) | semantic_miss (held off the part although P_target was on it: the ranking's choice)."""
        if self.wrong_object:
            return "wrong_object"
        if not held:
            return "geometric_miss"
        if strict:
            return "success"
        precision = self.grounding_precision
        return "grounding_miss" if precision is None or precision < GROUNDING_MIN_PRECISION else "semantic_miss"

    def chance(self) -> dict[str, int]:
        """Counts behind the row's chance rate: held candidates, and those aligned by each rule."""
        return {"held": int(self.held.sum())} | {rule: int((self.held & a).sum()) for rule, a in self.aligned.items()}


def _grounding_precision(ctx, part: str | None, tau_s: float) -> float | None:
    """The share of P_target (at ``tau_s``) on the asked part of the judged object
    (pipeline.evaluation.grounding_check against that part); None for a whole-object ask."""
    from ovgrasp_studio.pipeline.evaluation import grounding_check

    if part is None:
        return None
    return grounding_check(ctx, tau_s, part=part)["precision"]


def judge_g_star(session_id: str, store_root, part: str | None, meant: dict | None = None) -> dict:
    """A grid trial's verdict (Table IV, Fig. 2): the session ran the method alone (observe …
    rank), and g* is the one candidate simulated, by the same trial and seed the simulate stage
    gives every candidate (an outcome does not depend on which others are simulated), so it is
    the verdict a full session would give at a hundredth of the MuJoCo time. The outcome is
    kept in the session as a ``bench_g_star`` annotation."""
    from ovgrasp_studio.pipeline.evaluation import _object
    from ovgrasp_studio.pipeline.graph import RunContext
    from ovgrasp_studio.pipeline.models import default_models
    from ovgrasp_studio.pipeline.params import PipelineParams
    from ovgrasp_studio.pipeline.source import Source
    from ovgrasp_studio.session import SessionStore
    from ovgrasp_studio.simulation.table import run_trials_on_table

    session = SessionStore(store_root).open(session_id, write=True)
    try:
        params = PipelineParams.of_session(session.manifest)
        ctx = RunContext(session=session, params=params, inputs=session.manifest["inputs"], models=default_models(),
                         source=Source.from_inputs(session.manifest["inputs"]), progress=False)
        best = ctx.files.best("rank")
        k, mode = best["best"], best.get("mode")
        if k is None:
            return AskJudge.no_grasp(mode)
        outcome = run_trials_on_table(_object(ctx), ctx.files.poses()[[k]], object_pose=ctx.files.object_pose(),
                                      seed=params.seed, progress=False)[0].to_dict()
        verdict = AskJudge.of_outcomes(ctx, [outcome], part, params.ranking.tau_s, meant).verdict(0, mode)
        verdict["best"] = int(k)
        session.add_annotation("bench_g_star", {"candidate": int(k), "outcome": outcome, "verdict": verdict},
                               reason="bench grid trial: g* alone simulated")
        session.save_manifest()
        return verdict
    finally:
        session.close()
