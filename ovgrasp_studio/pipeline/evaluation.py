"""Evaluation as stages: simulate every candidate once, then judge the ranking against it.

Files (``stages/<stage>/``):
  simulate  outcomes.json          one TrialOutcome per candidate (never per parameter set)
  rank      ranking.parquet        idx, rank (−1 = discarded), score_final/sem/geo, contacts
            best.json              g*, its scores, |P_target|, or the grounding failure
  judge     candidates.parquet     per candidate: success, reason, semantic_ok, fingers_on_part,
                                   contact_dist_left/right (m to the target part), failure_type
            verdict.json           g*'s outcome, failure type, and the grounding check
  rollouts  rollout_<k>.npz        MuJoCo rollouts of the current top-N (cached per candidate)
Read and written through pipeline/files (``ctx.files``).

Failure taxonomy (per candidate, and for g*):
  grounding_miss  P_target empty, or mostly off the ground-truth part (its points' GT part)
  semantic_miss   held, but a finger's contact lies more than 2 cm from the part asked for
                  (pipeline/alignment.py: the paper's SAR rule)
  geometric_miss  collision_at_start, approach_collision, no_contact, knocked_over,
                  slipped_during_lift, dropped_in_shake (simulation.outcome.REASONS)
  success         held by the asked-for part (or anywhere, when the instruction names no part)
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.pipeline.graph import RunContext

GEOMETRIC_REASONS = ("collision_at_start", "approach_collision", "no_contact", "knocked_over",
                     "slipped_during_lift", "dropped_in_shake")
GROUNDING_MIN_PRECISION = 0.5    # P_target counts as "on the part" when ≥ half its points are


def _object(ctx: RunContext):
    """The object the judge judges against: the one the chosen instance actually is (the majority
    ground-truth id of its points; StageFiles.judged_object), not the one the instruction meant."""
    def load():
        models = ctx.source.object_models(ctx.session.path)
        return models[ctx.files.judged_object()] if len(models) > 1 else ctx.source.object_model(ctx.session.path)

    return ctx.remember("object_model", load)


def meant_index(ctx: RunContext, category: str | None, relation: str | None) -> int | None:
    """The scene object (index into observation.json's object_names) that an ask for ``category``
    with ``relation`` means, by the ground truth: the only object of that category; among several,
    the one the relation names when the scene rule (perception.segment_scene.pick) is applied to
    their ground-truth points; the only object of a one-object scene; else None."""
    from ovgrasp_studio.perception.segment_scene import pick

    scene = ctx.files.scene_cloud()
    names = ctx.files.observation().get("object_names") or []
    candidates = [i for i, n in enumerate(names) if n.split("/")[0] == category]
    if len(candidates) == 1:
        return candidates[0]
    if len(candidates) > 1 and relation and scene is not None and scene.object_id is not None:
        present = [i for i in candidates if (scene.object_id == i).any()]
        truth = [{"points": int((scene.object_id == i).sum()),
                  "centroid": scene.points[scene.object_id == i].mean(axis=0).tolist()} for i in present]
        camera = ctx.files.observation().get("camera")
        j, _, _ = pick(truth, relation, None if camera is None else np.asarray(camera["pose"]))
        return present[j] if j is not None else None
    return 0 if len(names) == 1 else None


def instance_check(ctx: RunContext) -> dict | None:
    """Which object the method picked, which one the instruction meant, and the chosen instance's
    IoU with the picked object's ground-truth points in the scene cloud (evaluation only).

    The meant object: the only scene object of the instruction's category; among several of it,
    the one the instruction's relation names when the same rule (perception.segment_scene.pick) is
    applied to the ground-truth objects (meant_index); None when the instruction singles out none."""
    from ovgrasp_studio.perception.segment_scene import evaluate
    from ovgrasp_studio.simulation.table import TABLE_TOP_Z

    record, scene, labels = ctx.files.segmentation(), ctx.files.scene_cloud(), ctx.files.scene_labels()
    if record is None or scene is None or labels is None or scene.object_id is None or record.get("chosen") is None:
        return None
    names = ctx.files.observation().get("object_names") or []
    picked = ctx.files.judged_object()
    from ovgrasp_studio.perception.segment_scene import SceneSegmentation

    seg = SceneSegmentation(labels=labels, plane=None, table_z=None, clusters=[], chosen=record["chosen"], rule="")
    iou = evaluate(seg, scene.object_id)
    target = ctx.files.target(required=False) or {}
    meant = meant_index(ctx, target.get("object"), target.get("relation"))
    wrong = meant is not None and meant != picked
    return {"picked_object": names[picked] if picked < len(names) else None, "picked_index": picked,
            "meant_object": names[meant] if meant is not None else None, "wrong_object": bool(wrong),
            "instance_iou": round(float(iou["instance_iou"]), 4), "table_z_error_mm":
            None if record.get("table_z") is None else round(abs(float(record["table_z"]) - TABLE_TOP_Z) * 1e3, 3),
            "note": (f"the method picked {names[picked]}, the instruction meant {names[meant]}: judged against "
                     f"{names[picked]}, the object it actually grasped") if wrong else None}


def run_simulate(ctx: RunContext) -> dict:
    from ovgrasp_studio.simulation.table import BELOW_TABLE, run_trials_on_table

    # the trials fork worker processes: no thread of ours may be inside an import (holding its
    # module lock) at that moment, or a child that imports the same module waits forever
    ctx.models.settle()
    poses = ctx.files.poses()
    with ctx.bar(len(poses), "MuJoCo trials", "trial") as bar:
        results = run_trials_on_table(_object(ctx), poses, object_pose=ctx.files.object_pose(),
                                      seed=ctx.params.seed, progress=bar)
    outcomes = [o.to_dict() for o in results]
    ctx.files.write_outcomes(outcomes)
    below = sum(o["detail"] == BELOW_TABLE for o in outcomes)
    return {"trials": len(outcomes) - below, "below_table": below,
            "successes": int(sum(o["success"] for o in outcomes))}


def load_outcomes(ctx: RunContext) -> list[dict] | None:
    if not ctx.source.has_ground_truth:
        return None
    return ctx.files.outcomes()


def ranking_inputs(ctx: RunContext):
    """(cache, Score_geo, S(p)) for ranking; the collision filter's drops get Score_geo = −inf."""
    from ovgrasp_studio.ranking import build_cache

    def build():
        files = ctx.files
        scores = files.point_scores()
        return build_cache(files.cloud().points, files.poses(), scores, contact_dist=files.contacts()), scores

    cache, scores = ctx.remember("ranking_cache", build)
    return cache, ctx.files.q_geo(), scores


def score_familiarity(session) -> dict | None:
    """The score stage's familiarity record (grounding/familiarity.py); None for scorers without one."""
    return ((session.manifest["stages"].get("score") or {}).get("summary") or {}).get("familiarity")


def scorer_familiar(session) -> bool:
    """False when the score stage found the target phrase far from all the offline scorer learned."""
    known = score_familiarity(session)
    return known is None or bool(known["familiar"])


def rank_session(ctx: RunContext, params, cache, geo, scores):
    """Eq. 9 or the geometry-only fallback (ranking.rank_with_fallback), as the session's params say."""
    from ovgrasp_studio.ranking import rank_with_fallback

    return rank_with_fallback(cache, geo, params, scores, eligible=ctx.files.kept(),
                              familiar=scorer_familiar(ctx.session), unknown_target=ctx.params.unknown_target)


def rank_now(ctx: RunContext, params=None):
    cache, geo, scores = ranking_inputs(ctx)
    return rank_session(ctx, (params or ctx.params).ranking, cache, geo, scores)


def run_rank(ctx: RunContext) -> dict:
    ranking = rank_now(ctx)
    ctx.memo["ranking"] = ranking
    return ctx.files.write_ranking("rank", ranking)


# --- judging --------------------------------------------------------------------------
def alignment(ctx: RunContext) -> dict[str, np.ndarray] | None:
    """Per candidate (K,): semantic_ok (Sec. IV-B's delta rule), fingers_on_part (the strict
    label rule) and contact_dist (K, 2) to the target part; None without ground truth."""
    from ovgrasp_studio.pipeline.alignment import PartAlignment, fingers_on_part

    outcomes = load_outcomes(ctx)
    if outcomes is None:
        return None

    def build():
        check = PartAlignment(_object(ctx), ctx.files.target()["part"])
        ok, dist = check.judge(outcomes)
        return {"semantic_ok": ok, "contact_dist": dist,
                "fingers_on_part": np.array([fingers_on_part(o, check.target_part) for o in outcomes], bool)}

    return ctx.remember("alignment", build)


def failure_type(outcome: dict | None, semantic_ok: bool, grounding_ok: bool) -> str:
    """The taxonomy above for one candidate; semantic_ok from alignment()."""
    if outcome is None:
        return "unjudged"
    if outcome["success"]:
        return "success" if semantic_ok else "semantic_miss"
    return "grounding_miss" if not grounding_ok else "geometric_miss"


def candidate_failure_type(ctx: RunContext, k: int | None, grounding_ok: bool) -> str:
    outcomes = load_outcomes(ctx)
    if k is None or outcomes is None:
        return "unjudged"
    return failure_type(outcomes[k], bool(alignment(ctx)["semantic_ok"][k]), grounding_ok)


PARSED = object()      # grounding_check's default part: the one the parser read


def grounding_check(ctx: RunContext, tau_s: float, part=PARSED) -> dict:
    """Is P_target on the ground-truth part? (evaluation only: reads the GT labels). ``part``: the
    part to check against (the benchmark's asked part); by default the one the parser read."""
    pc = ctx.files.cloud()
    target = {"part": ctx.files.target()["part"] if part is PARSED else part}
    in_target = ctx.files.point_scores(stored=True) > tau_s     # float32, as the judge always compared
    if not in_target.any():
        return {"ok": False, "reason": "P_target is empty", "precision": 0.0, "recall": 0.0, "iou": 0.0}
    names = ctx.files.part_names()
    k = ctx.files.judged_object()
    if target["part"] is not None and pc.part_id is not None and target["part"] not in names:
        # an open-vocabulary part the object's labels do not have ("the spout of a mug"): nothing
        # to check P_target against, so no grounding can be credited
        return {"ok": False, "reason": f"the object has no labelled part {target['part']!r} (its parts: "
                f"{', '.join(names)}): the grounding cannot be judged", "precision": 0.0, "recall": 0.0, "iou": 0.0,
                "target_points": int(in_target.sum()), "evaluable": False}
    if target["part"] is None or pc.part_id is None:
        on_part = pc.object_id == k if pc.object_id is not None else np.ones(len(in_target), bool)
    else:
        on_part = (pc.part_id == names.index(target["part"])) & (pc.object_id == k)
    inter = float(np.count_nonzero(in_target & on_part))
    precision = inter / int(np.count_nonzero(in_target))
    recall = inter / max(int(np.count_nonzero(on_part)), 1)
    iou = inter / max(int(np.count_nonzero(in_target | on_part)), 1)
    ok = bool(precision >= GROUNDING_MIN_PRECISION)
    return {"ok": ok, "reason": None if ok else f"only {precision:.0%} of P_target lies on the {target['part']}",
            "precision": float(precision), "recall": float(recall), "iou": float(iou),
            "target_points": int(in_target.sum())}


def best_verdict(ctx: RunContext, best: int, grounding_ok: bool) -> dict:
    """g*'s cached outcome and semantic check (the verdict's fields beyond best and grounding)."""
    outcomes = load_outcomes(ctx)
    if outcomes is None:
        return {"failure_type": "unjudged", "success": None, "semantic_ok": None, "fingers_on_part": None,
                "contact_dist_m": None, "reason": "not simulated", "detail": None}
    outcome, aligned = outcomes[best], alignment(ctx)
    ok = bool(aligned["semantic_ok"][best])
    return {"failure_type": failure_type(outcome, ok, grounding_ok), "success": bool(outcome["success"]),
            "semantic_ok": ok, "fingers_on_part": bool(aligned["fingers_on_part"][best]),
            "contact_dist_m": [None if np.isnan(d) else round(float(d), 4) for d in aligned["contact_dist"][best]],
            "reason": outcome["reason"], "detail": outcome.get("detail")}


def judge(ctx: RunContext, ranking) -> tuple[dict[str, np.ndarray], dict]:
    outcomes = load_outcomes(ctx)
    grounding = grounding_check(ctx, ranking.params.tau_s)
    k = len(ranking.score_sem)
    aligned = alignment(ctx) or {"semantic_ok": np.zeros(k, bool), "fingers_on_part": np.zeros(k, bool),
                                 "contact_dist": np.full((k, 2), np.nan)}
    types = [failure_type(outcomes[i] if outcomes else None, bool(aligned["semantic_ok"][i]), grounding["ok"])
             for i in range(k)]
    columns = {
        "idx": np.arange(k),
        "success": np.array([bool(outcomes[i]["success"]) if outcomes else False for i in range(k)]),
        "reason": [outcomes[i]["reason"] if outcomes else "not simulated" for i in range(k)],
        "semantic_ok": aligned["semantic_ok"],
        "fingers_on_part": aligned["fingers_on_part"],
        "contact_dist_left": aligned["contact_dist"][:, 0], "contact_dist_right": aligned["contact_dist"][:, 1],
        "failure_type": types,
    }
    best = ranking.best
    if best is None:
        verdict = {"best": None, "failure_type": "grounding_miss", "reason": ranking.failure}
    else:
        verdict = {"best": best} | best_verdict(ctx, best, bool(grounding["ok"]))
    verdict["grounding"] = grounding
    verdict["simulated"] = outcomes is not None
    verdict["instance"] = instance_check(ctx)
    return columns, verdict


def index_rows(columns: dict, ranking) -> list[dict]:
    return [{"idx": int(i), "score_final": float(ranking.score_final[i]), "score_sem": float(ranking.score_sem[i]),
             "score_geo": float(ranking.score_geo[i]), "success": int(columns["success"][i]),
             "reason": columns["reason"][i], "failure_type": columns["failure_type"][i]}
            for i in range(len(columns["idx"]))]


def run_judge(ctx: RunContext) -> dict:
    ranking = ctx.memo.get("ranking") or rank_now(ctx)
    columns, verdict = judge(ctx, ranking)
    ctx.files.write_judgement("judge", columns, verdict)
    ctx.memo["index_rows"] = index_rows(columns, ranking)
    return {"failure_type": verdict["failure_type"], "success": verdict.get("success")}


def run_rollouts(ctx: RunContext) -> dict:
    """Rollouts of the current top-N, re-simulated with recording on (deterministic per seed)."""
    from ovgrasp_studio.simulation import run_trial

    ranking = ctx.memo.get("ranking") or rank_now(ctx)
    top = [int(i) for i in ranking.order[:ctx.params.record_rollouts]]
    poses, outcomes = ctx.files.poses(), load_outcomes(ctx)
    from ovgrasp_studio.simulation.outcome import check_protocol

    check_protocol(outcomes, f"session {ctx.session.id}")   # rollouts of this protocol, outcomes of another
    todo = [k for k in top if not ctx.files.has_rollout(k) and outcomes[k]["reason"] != "collision_at_start"]
    with ctx.bar(len(todo), "MuJoCo, recorded", "rollout") as bar:
        for k in todo:
            outcome = run_trial(_object(ctx), poses[k], object_pose=ctx.files.object_pose(), seed=ctx.params.seed,
                                record=True)
            ctx.files.write_rollout(k, outcome.rollout)
            bar.update(1)
    return {"candidates": top}
