"""The joint ranking (Eq. 5–9) in the recording: the final candidates coloured by
Score_final, g* highlighted with its contact set C(g*), and a table of every candidate's
scores and simulated outcome for the dataframe view (one row per ``rank`` step).

The same functions log the session's ranking and each re-rank variant (``rank@<name>``,
``judge@<name>``), each under its own entity paths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

from ovgrasp_studio.escape import for_terminal
from ovgrasp_studio.pipeline.wording import NOT_SIMULATED, held_words
from ovgrasp_studio.recording import colors
from ovgrasp_studio.recording.data import SessionData
from ovgrasp_studio.recording.wireframe import grasp_strips, per_strip

TIMELINE = "rank"            # rows of the ranking table: 1..R ranked, then the discarded ones
RANKED_RADIUS = (0.0003, 0.0014)   # thin for the lowest Score_final, thick for the highest: the best pop out
DISCARDED_RADIUS = 0.0004
BEST_RADIUS = 0.002
SCORE_COLORMAP = "autumn"    # red (low Score_final) → yellow (high); none of the other colours
# The viewer orders an entity's columns by name (case-sensitive), so the paper's capitalised
# score names come first.
TABLE_COLUMNS = ("Score_final", "Score_geo", "Score_sem", "candidate", "contacts", "failure_type", "outcome",
                 "semantic_ok", "status")
TABLE_DECIMALS = 4           # the table is for reading; the session keeps full precision


@dataclass(frozen=True)
class RankingPaths:
    """Where one ranking (the session's or a variant's) goes in the recording."""

    rank_stage: str
    judge_stage: str | None
    grasps: str          # 3D root: ranked / discarded / best
    table: str           # the dataframe entity

    @classmethod
    def main(cls) -> "RankingPaths":
        return cls("rank", "judge", "/world/grasps", "/tables/ranking")

    @classmethod
    def variant(cls, name: str, info: dict) -> "RankingPaths":
        safe = rr.escape_entity_path_part(name)
        return cls(info.get("rank_stage") or f"rank@{name}", info.get("judge_stage"),
                   f"/world/variants/{safe}/grasps", f"/tables/variants/{safe}")


@dataclass(frozen=True)
class RankingRows:
    """One ranking read back from the session, rows in table order."""

    idx: np.ndarray
    rank: np.ndarray              # −1: discarded (Score_sem = 0 or not eligible)
    score_final: np.ndarray
    score_sem: np.ndarray
    score_geo: np.ndarray
    contacts: np.ndarray
    best: dict
    outcome: list[str]            # pipeline/wording.py: "held, on the handle", "not held: ...", "not simulated"
    failure_type: list[str]
    semantic_ok: list[bool | None]


def _table_order(table: dict) -> np.ndarray:
    rank = np.asarray(table["rank"])
    ranked = np.flatnonzero(rank >= 0)
    rest = np.flatnonzero(rank < 0)
    return np.concatenate([ranked[np.argsort(rank[ranked], kind="stable")],
                           rest[np.argsort(-np.asarray(table["score_geo"])[rest], kind="stable")]])


def load_ranking(data: SessionData, paths: RankingPaths) -> RankingRows | None:
    if not data.ready(paths.rank_stage, "ranking.parquet", "best.json", what="the ranked grasps"):
        return None
    table = data.files.ranking(paths.rank_stage)
    best = data.files.best(paths.rank_stage)
    order = _table_order(table)
    idx = np.asarray(table["idx"], np.int64)[order]
    judged = None
    if paths.judge_stage and data.session.stage_status(paths.judge_stage) == "complete" \
            and data.session.has(paths.judge_stage, "candidates.parquet"):
        judged = data.files.judged(paths.judge_stage)
        by_idx = {int(i): j for j, i in enumerate(np.asarray(judged["idx"]))}
    outcomes = data.files.outcomes()
    part = (data.files.target(required=False) or {}).get("part")
    outcome, failure, semantic = [], [], []
    for i in idx:
        if judged is not None and int(i) in by_idx:
            j = by_idx[int(i)]
            outcome.append(held_words(bool(judged["success"][j]), str(judged["reason"][j]),
                                      bool(judged["semantic_ok"][j]), part))
            failure.append(str(judged["failure_type"][j]))
            semantic.append(bool(judged["semantic_ok"][j]))
        elif outcomes is not None and outcomes[int(i)] is not None:
            o = outcomes[int(i)]
            outcome.append(held_words(bool(o["success"]), str(o["reason"]), None, part))
            failure.append("unjudged")
            semantic.append(None)
        else:
            outcome.append(NOT_SIMULATED)
            failure.append("unjudged")
            semantic.append(None)
    col = lambda name, dtype: np.asarray(table[name], dtype)[order]  # noqa: E731
    # words made of the session's files (part names, reasons) go into labels and the table as shown text
    outcome, failure = [for_terminal(o) for o in outcome], [for_terminal(f) for f in failure]
    return RankingRows(idx, col("rank", np.int64), col("score_final", np.float64), col("score_sem", np.float64),
                       col("score_geo", np.float64), col("contacts", np.int64), best, outcome, failure, semantic)


def _kept(data: SessionData, k: int) -> np.ndarray:
    if data.files.has_trajectory():
        traj = data.files.trajectory()
        if "kept" in traj:
            return np.asarray(traj["kept"], bool)
    return np.ones(k, bool)


def status_of(rank: int, kept: bool) -> str:
    if rank >= 0:
        return "ranked"
    return "dropped by the collision filter" if not kept else "discarded: Score_sem = 0"


def grasp_label(rows: RankingRows, j: int) -> str:
    return (f"candidate {rows.idx[j]}" + (f", rank {rows.rank[j] + 1}" if rows.rank[j] >= 0 else "")
            + f": Score_final {rows.score_final[j]:.3f} (sem {rows.score_sem[j]:.3f}, geo {rows.score_geo[j]:.3f})"
            + f" → {rows.outcome[j]}")


def score_radii(score: np.ndarray) -> np.ndarray:
    lo, hi = RANKED_RADIUS
    span = score.max() - score.min() if len(score) else 0.0
    t = (score - score.min()) / span if span > 0 else np.ones_like(score)
    return (lo + (hi - lo) * t).astype(np.float32)


def log_grasps(rec: rr.RecordingStream, data: SessionData, paths: RankingPaths, rows: RankingRows) -> None:
    if not data.ready("generate", "poses.npy", what="the final grasp poses"):
        return
    poses = data.files.poses()
    ranked = rows.rank >= 0
    if ranked.any():
        score = rows.score_final[ranked]
        rec.log(f"{paths.grasps}/ranked", rr.LineStrips3D(
            grasp_strips(poses[rows.idx[ranked]]), radii=per_strip(score_radii(score)),
            colors=per_strip(colors.colormap(score, name=SCORE_COLORMAP)),
            labels=per_strip(np.asarray([grasp_label(rows, j) for j in np.flatnonzero(ranked)])), show_labels=False),
            static=True)
        rec.log(f"{paths.grasps}/ranked", rr.AnyValues(
            description=f"{int(ranked.sum())} ranked grasps, colour = Score_final over "
                        f"[{score.min():.3f}, {score.max():.3f}] ({SCORE_COLORMAP})"), static=True)
    if (~ranked).any():
        rec.log(f"{paths.grasps}/discarded", rr.LineStrips3D(
            grasp_strips(poses[rows.idx[~ranked]]), radii=DISCARDED_RADIUS, colors=colors.DISCARDED,
            labels=per_strip(np.asarray([grasp_label(rows, j) for j in np.flatnonzero(~ranked)])), show_labels=False),
            static=True)
    best = rows.best.get("best")
    if best is None:
        data.note("WARN", f"{paths.rank_stage}: no grasp was chosen (grounding failure): {rows.best.get('failure')}")
        return
    j = int(np.flatnonzero(rows.idx == best)[0])
    rec.log(f"{paths.grasps}/best", rr.LineStrips3D(grasp_strips(poses[best:best + 1]), radii=BEST_RADIUS,
                                                    colors=colors.BEST, labels=["g*", ""], show_labels=True),
            static=True)
    rec.log(f"{paths.grasps}/best", rr.AnyValues(description="g* = " + grasp_label(rows, j)), static=True)
    log_contacts(rec, data, f"{paths.grasps}/best/contacts", best, float(rows.best.get("params", {}).get(
        "r_grip", data.params.get("r_grip", 0.05))))


def log_contacts(rec: rr.RecordingStream, data: SessionData, path: str, best: int, r_grip: float) -> None:
    """C(g*) of Eq. (5): the cloud points within r_grip of g*'s finger surface."""
    if not (data.ready("contacts", "contact_dist.npy", what="C(g*)") and data.files.has_points()):
        return
    dist = data.files.contacts()
    inside = np.asarray(dist[best], np.float32) < r_grip
    radius = data.cached("radius", lambda: 0.002)
    rec.log(path, rr.Points3D(data.files.points()[inside], colors=colors.CONTACTS, radii=1.3 * radius), static=True)
    rec.log(path, rr.AnyValues(description=f"C(g*): {int(inside.sum())} points within r_grip = {r_grip:g} m"),
            static=True)


def log_table(rec: rr.RecordingStream, data: SessionData, paths: RankingPaths, rows: RankingRows) -> None:
    """One row per candidate on the ``rank`` timeline, for the dataframe view."""
    kept = _kept(data, int(rows.idx.max()) + 1 if len(rows.idx) else 0)
    n = len(rows.idx)
    semantic = ["—" if s is None else ("yes" if s else "no") for s in rows.semantic_ok]
    rec.send_columns(paths.table, indexes=[rr.TimeColumn(TIMELINE, sequence=np.arange(1, n + 1))],
                     columns=rr.AnyValues.columns(
                         candidate=rows.idx, Score_final=rows.score_final.round(TABLE_DECIMALS),
                         Score_sem=rows.score_sem.round(TABLE_DECIMALS), Score_geo=rows.score_geo.round(TABLE_DECIMALS),
                         contacts=rows.contacts, outcome=rows.outcome,
                         failure_type=rows.failure_type, semantic_ok=semantic,
                         status=[status_of(int(r), bool(kept[i])) for r, i in zip(rows.rank, rows.idx)]))


def log_ranking(rec: rr.RecordingStream, data: SessionData, paths: RankingPaths) -> RankingRows | None:
    rows = load_ranking(data, paths)
    if rows is None:
        return None
    log_grasps(rec, data, paths, rows)
    log_table(rec, data, paths, rows)
    return rows
