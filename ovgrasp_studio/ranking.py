"""Geometry–semantics joint ranking, the paper's Eq. (5)–(9), re-rankable in milliseconds.

    C(g)        = {p ∈ P : min_{q ∈ F(g)} ‖p − q‖ < r_grip}                       (5)
    Score_sem   = |{p ∈ C(g) : min_{p_t ∈ P_target} ‖p − p_t‖ < δ}| / |C(g)|        (6)
    Score_geo   = Q_geo(g, P)                                                       (7)
    Score_final = w_sem · Score_sem + (1 − w_sem) · Score_geo                       (8)
    g*          = argmax over {g : Score_sem(g) > 0} of Score_final                 (9)

Everything that does not depend on (tau_s, delta, r_grip, w_sem) is computed once into a
RankingCache: the distance from every cloud point to each candidate's finger surface, and
the distance from every cloud point to P_target for each distinct P_target. P_target =
{p : S(p) > tau_s} and S(p) takes at most one value per view (Eq. 4 takes a max of the
per-view best scores), so there are at most V + 1 distinct target sets: one nearest-
neighbour query per level, then any tau_s is a lookup. A parameter change is then two
comparisons and one matrix-vector product over K × N.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ovgrasp_studio import gripper
from ovgrasp_studio.configs import knob
from ovgrasp_studio.errors import InvalidInputError

R_GRIP_MAX = 0.10   # m; the largest r_grip the studio's sliders offer


@dataclass(frozen=True)
class RankingParams:
    """The four inference-time knobs; w_geo is derived, so w_sem + w_geo = 1 always holds."""

    # the scale of tau_s is the scorer's (see grounding.fusion)
    tau_s: float = knob(0.5, "semantic threshold on S(p), Eq. 4")
    delta: float = knob(0.02, "contact distance to P_target counted as semantic, Eq. 6 (m)")
    r_grip: float = knob(0.05, "radius around the fingers whose points are contacts, Eq. 5 (m)")
    # Eq. (8); the paper leaves it to the user. 0.85: the best strict H-Mean over w_sem in 0..1
    # (steps of 0.05) on the VALIDATION split (benchmark v2, 24 seen categories, 73 part asks,
    # `bench sweep benchmarks/results/bench-val`): 63.0 % against 59.7 % at the v1 choice 0.35, a
    # gain of ~3 trials, the same from tau_s 0.14 to 0.44; w_sem = 1 drops GSR to 42 %.
    w_sem: float = knob(0.85, "weight of Score_sem in Score_final, Eq. 8 (w_geo = 1 - w_sem)")

    def __post_init__(self):
        for name, lo, hi in (("delta", 0.0, 0.5), ("r_grip", 0.0, R_GRIP_MAX), ("w_sem", 0.0, 1.0)):
            value = getattr(self, name)
            if not (np.isfinite(value) and lo <= value <= hi) or (name != "w_sem" and value == 0):
                span = f"[{lo:g}, {hi:g}]" if name == "w_sem" else f"({lo:g}, {hi:g}]"   # w_sem 0 is geometry-only
                raise InvalidInputError(f"ranking parameter {name}={value} is outside {span}",
                                        hint=f"choose {name} in {span}")
        if not np.isfinite(self.tau_s):
            raise InvalidInputError(f"tau_s must be a finite number, got {self.tau_s}")

    @property
    def w_geo(self) -> float:
        return 1.0 - self.w_sem

    def to_dict(self) -> dict:
        return {"tau_s": self.tau_s, "delta": self.delta, "r_grip": self.r_grip, "w_sem": self.w_sem}


@dataclass(frozen=True, eq=False)
class RankingCache:
    contact_dist: np.ndarray        # (K, N) float32: point → nearest finger surface point of candidate k
    levels: np.ndarray              # (L,) sorted distinct finite values of S(p)
    target_dist: np.ndarray         # (L, N) float32: point → nearest point with S ≥ levels[i]

    @property
    def num_candidates(self) -> int:
        return self.contact_dist.shape[0]

    def target_distance(self, tau_s: float) -> np.ndarray | None:
        """Distance of every point to P_target = {S > tau_s}, or None when P_target is empty."""
        level = int(np.searchsorted(self.levels, tau_s, side="right"))
        return None if level >= len(self.levels) else self.target_dist[level]

    def target_size(self, tau_s: float, point_scores: np.ndarray) -> int:
        return int(np.count_nonzero(point_scores > tau_s))


def _check(points, poses, point_scores) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    points = np.asarray(points, dtype=np.float32)
    poses = np.asarray(poses, dtype=np.float32)
    scores = np.asarray(point_scores, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0 or not np.isfinite(points).all():
        raise InvalidInputError(f"ranking needs a finite (N, 3) cloud, got shape {points.shape}")
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or not np.isfinite(poses).all():
        raise InvalidInputError(f"ranking needs finite (K, 4, 4) grasp poses, got shape {poses.shape}")
    if scores.shape != (len(points),):
        raise InvalidInputError(f"S(p) has shape {scores.shape}, expected ({len(points)},): one score per point")
    return points, poses, scores


def build_cache(points, poses, point_scores, *, contact_dist: np.ndarray | None = None) -> RankingCache:
    """Precompute what re-ranking needs. S(p) is −inf (or NaN) for points in no view's mask.

    ``contact_dist`` may come from the session (it depends on the grasps, not on S(p)).
    """
    from scipy.spatial import cKDTree   # here, not at import: 0.6 s that `ovgrasp-studio --help` need not pay

    points, poses, scores = _check(points, poses, point_scores)
    contact = contact_distances(points, poses) if contact_dist is None else np.asarray(contact_dist, np.float32)
    if contact.shape != (len(poses), len(points)):
        raise InvalidInputError(f"contact distances have shape {contact.shape}, expected {(len(poses), len(points))}")

    finite = np.isfinite(scores)
    levels = np.unique(scores[finite])
    target = np.empty((len(levels), len(points)), dtype=np.float32)
    for i, level in enumerate(levels):
        members = points[finite & (scores >= level)]
        target[i] = cKDTree(members).query(points, k=1)[0]
    return RankingCache(contact_dist=contact, levels=levels, target_dist=target)


def contact_distances(points, poses, chunk: int = 25) -> np.ndarray:
    """(K, N): distance from every point to the nearest finger surface point F(g) of each grasp.

    torch.cdist (matrix-product form), imported here so re-ranking stays torch-free: for
    K = 100, N = 4096 it is 8x faster than the numpy einsum it replaced (timed side by side in
    benchmarks/bench_latency.py).
    """
    import torch

    points = torch.from_numpy(np.ascontiguousarray(points, dtype=np.float32))
    fingers = torch.from_numpy(gripper.finger_surface_points(np.asarray(poses, dtype=np.float32)).astype(np.float32))
    out = np.empty((len(fingers), len(points)), dtype=np.float32)
    for start in range(0, len(fingers), chunk):
        f = fingers[start:start + chunk]                                   # (c, M, 3)
        out[start:start + chunk] = torch.cdist(points.expand(len(f), -1, -1), f).amin(dim=2).numpy()
    return out


@dataclass(frozen=True, eq=False)
class Ranking:
    params: RankingParams
    score_sem: np.ndarray      # (K,)
    score_geo: np.ndarray      # (K,)
    score_final: np.ndarray    # (K,)
    contact_count: np.ndarray  # (K,) |C(g)|
    order: np.ndarray          # candidates with Score_sem > 0, best first (Eq. 9's feasible set)
    target_size: int           # |P_target|
    failure: str | None = field(default=None)  # why there is no g*, when there is none
    mode: str = "semantic"     # "semantic": Eq. 9; "geometry_only": Q_geo alone (rank_with_fallback)
    note: str | None = None    # why the mode, when it is not Eq. 9

    @property
    def best(self) -> int | None:
        return int(self.order[0]) if len(self.order) else None

    def table(self) -> list[dict]:
        """One row per candidate, ranked ones first in rank order, discarded ones after."""
        rank_of = {int(c): r for r, c in enumerate(self.order)}
        rows = [{"idx": i, "rank": rank_of.get(i), "score_final": float(self.score_final[i]),
                 "score_sem": float(self.score_sem[i]), "score_geo": float(self.score_geo[i]),
                 "contacts": int(self.contact_count[i])} for i in range(len(self.score_sem))]
        return sorted(rows, key=lambda r: (r["rank"] is None, r["rank"] if r["rank"] is not None else -r["score_geo"]))


def rank(cache: RankingCache, score_geo, params: RankingParams, point_scores=None, eligible=None, *,
         require_semantic: bool = True) -> Ranking:
    """Eq. (5)–(9) from the cache: no nearest-neighbour search, no re-sampling, no simulation.

    ``eligible`` (K,) bool excludes candidates from selection (e.g. those the collision
    filter dropped); their scores are still reported. ``require_semantic=False`` drops
    Eq. (9)'s Score_sem > 0 condition, so every eligible candidate is ranked by Eq. (8)
    alone: with w_sem = 0 that is the geometry-only baseline (bench's "6-DoF GraspNet" row).
    """
    geo = np.asarray(score_geo, dtype=np.float64)
    if geo.shape != (cache.num_candidates,):
        raise InvalidInputError(f"Score_geo has shape {geo.shape}, expected ({cache.num_candidates},)")
    contact = cache.contact_dist < params.r_grip                      # (K, N), Eq. (5)
    count = np.count_nonzero(contact, axis=1)
    target_dist = cache.target_distance(params.tau_s)
    if target_dist is None:
        sem = np.zeros(cache.num_candidates)
        target_size = 0
    else:
        near = target_dist < params.delta                             # (N,)
        # Eq. (6) numerator, counted exactly: a float32 matmul's last bits vary with the BLAS
        # path, which flipped near-ties between a run and its re-ranking
        hits = np.count_nonzero(contact & near, axis=1)
        sem = np.divide(hits, count, out=np.zeros(cache.num_candidates), where=count > 0)
        target_size = int(np.count_nonzero(point_scores > params.tau_s)) if point_scores is not None else -1
    final = params.w_sem * sem + params.w_geo * geo                  # Eq. (8)
    allowed = sem > 0 if require_semantic else np.ones(cache.num_candidates, dtype=bool)
    if eligible is not None:
        allowed = allowed & np.asarray(eligible, dtype=bool)
    feasible = np.flatnonzero(allowed)
    order = feasible[np.argsort(-final[feasible], kind="stable")]    # Eq. (9)
    failure = None
    if not require_semantic:
        failure = None if len(order) else "no eligible candidate (the collision filter dropped every grasp)"
    elif target_dist is None:
        failure = (f"grounding failure: P_target is empty at tau_s={params.tau_s:g} "
                   "(no point's fused score S(p) exceeds it); lower tau_s or correct a view's mask")
    elif not len(order):
        failure = (f"grounding failure: no candidate has Score_sem > 0 (no contact point within "
                   f"delta={params.delta:g} m of the {target_size if target_size >= 0 else ''} target points); "
                   "Eq. (9) has no argmax — raise delta or r_grip, lower tau_s, or sample more candidates")
    return Ranking(params=params, score_sem=sem, score_geo=geo, score_final=final, contact_count=count,
                   order=order, target_size=target_size, failure=failure)


UNKNOWN_TARGET = ("geometry", "none")


def rank_with_fallback(cache: RankingCache, score_geo, params: RankingParams, point_scores=None, eligible=None, *,
                       familiar: bool = True, unknown_target: str = "geometry") -> Ranking:
    """Eq. (9), or Q_geo alone when the method cannot know where the target is.

    The method cannot know it when the offline scorer never learned anything near the target
    phrase (``familiar`` False: grounding/familiarity.py) or when no point's S(p) clears tau_s.
    Then a semantic argmax is a guess, or there is none; ``unknown_target="geometry"`` ranks by
    Q_geo alone and says so (``mode="geometry_only"``, ``note``), ``"none"`` keeps Eq. 9's answer
    (no grasp when P_target is empty). Score_sem is still computed and reported either way.
    """
    if unknown_target not in UNKNOWN_TARGET:
        raise InvalidInputError(f"unknown_target={unknown_target!r}", hint=f"choose one of {', '.join(UNKNOWN_TARGET)}")
    semantic = rank(cache, score_geo, params, point_scores, eligible)
    empty = cache.target_distance(params.tau_s) is None
    if unknown_target == "none" or (familiar and not empty):
        return semantic
    why = ("the offline scorer never learned anything near the target phrase (grounding status: unfamiliar)"
           if not familiar else f"no point's S(p) clears tau_s={params.tau_s:g} (grounding status: no_target)")
    geometric = rank(cache, score_geo, replace(params, w_sem=0.0), point_scores, eligible, require_semantic=False)
    return replace(geometric, params=params, mode="geometry_only",
                   note=f"ranked by Q_geo alone: {why}; the grasp is not chosen for the asked part")


def rank_naive(points, poses, point_scores, score_geo, params: RankingParams) -> Ranking:
    """Eq. (5)–(9) straight from the definitions, one candidate at a time, no caches.

    The baseline the benchmark compares against, and the oracle the tests check rank() with.
    """
    from scipy.spatial import cKDTree

    points, poses, scores = _check(points, poses, point_scores)
    target = points[np.isfinite(scores) & (scores > params.tau_s)]
    target_tree = cKDTree(target) if len(target) else None
    k = len(poses)
    sem, count = np.zeros(k), np.zeros(k, dtype=np.int64)
    for i in range(k):
        fingers = gripper.finger_surface_points(poses[i:i + 1])[0]
        d_finger = np.linalg.norm(points[:, None, :] - fingers[None, :, :], axis=2).min(axis=1)
        members = points[d_finger < params.r_grip]
        count[i] = len(members)
        if len(members) and target_tree is not None:
            sem[i] = np.mean(target_tree.query(members, k=1)[0] < params.delta)
    geo = np.asarray(score_geo, dtype=np.float64)
    final = params.w_sem * sem + params.w_geo * geo
    feasible = np.flatnonzero(sem > 0)
    order = feasible[np.argsort(-final[feasible], kind="stable")]
    failure = None if len(order) else "grounding failure: no candidate has Score_sem > 0"
    return Ranking(params=params, score_sem=sem, score_geo=geo, score_final=final, contact_count=count,
                   order=order, target_size=len(target), failure=failure)
