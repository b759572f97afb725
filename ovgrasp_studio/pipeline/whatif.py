"""The studio's what-if engine: Eq. (5)–(9) over one session or a batch, fast enough to drag.

LiveSession.rank (pipeline.live) re-ranks one session in ~1 ms, but a panel over 100 sessions
that also draws a GSR–SAR curve over w_sem would need 100 × (1 + curve points) rankings per
slider move. Three observations keep a move under 100 ms:

- the contact set C(g) of Eq. (5) depends on r_grip alone, so it is kept between moves as
  packed bits (K × N/8 bytes: it stays in cache) and rebuilt only when r_grip changes; for
  r_grip on the slider's 1 mm grid it is rebuilt from a uint8 copy of the distances (the grid
  steps below each distance), and |C(g)| is a lookup: a batch is memory-bound;
- Score_sem's numerator |C(g) ∩ {p : dist(p, P_target) < delta}| is then a popcount of
  two bit rows, so a delta or tau_s move reads 50 KB per session instead of 1.6 MB;
- for fixed (tau_s, delta, r_grip), Score_sem and Score_geo are fixed, and every w_sem on the
  curve is one argmax of Eq. (8) over the same Eq. (9) feasible set: a (W, K) product.

The counts are exact integers and Score_sem is the same float64 division ranking.rank does,
so scores and g* agree exactly (tests/test_notebook_whatif.py checks it against
LiveSession.rank and batch_whatif).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.pipeline import evaluation
from ovgrasp_studio.pipeline.live import BatchMetrics, LiveSession
from ovgrasp_studio.ranking import R_GRIP_MAX, RankingParams

CURVE_W_SEM = tuple(np.round(np.linspace(0.0, 1.0, 21), 2))   # the GSR–SAR curve's w_sem samples
R_GRID_STEP = 0.001                                              # m: the r_grip slider's step
R_GRID32 = np.round(np.arange(0, round(R_GRIP_MAX / R_GRID_STEP) + 1) * R_GRID_STEP, 6).astype(np.float32)


def grid_index(r_grip) -> int | None:
    """i with float32(r_grip) == R_GRID32[i] for a Python float on the grid, else None.

    ranking.rank compares float32 distances with a Python float in float32 (NEP 50), so
    d < r_grip ⟺ d < R_GRID32[i] ⟺ (number of grid values ≤ d) ≤ i, exactly."""
    if type(r_grip) is not float:
        return None
    i = int(round(r_grip / R_GRID_STEP))
    return i if 0 <= i < len(R_GRID32) and np.float32(r_grip) == R_GRID32[i] else None


def pack_rows(mask: np.ndarray) -> np.ndarray:
    """(R, N) bool → (R, ceil(N / 64)) uint64 bit rows (zero-padded), for popcount counting."""
    packed = np.packbits(mask, axis=1)
    pad = (-packed.shape[1]) % 8
    if pad:
        packed = np.pad(packed, ((0, 0), (0, pad)))
    return np.ascontiguousarray(packed).view(np.uint64)


class SessionEngine:
    """One finished session's what-ifs; every array it needs is loaded at construction."""

    def __init__(self, live: LiveSession):
        self.live = live
        self.cache, geo, self.point_scores = live.ranking_inputs()
        self.geo = np.asarray(geo, dtype=np.float64)
        self.eligible = np.asarray(live.files.kept(), dtype=bool)
        self.target_part = live.target_part
        # ranking.rank_with_fallback's rule: Q_geo alone when the scorer does not know the phrase
        # or P_target is empty (unless the session asked for Eq. 9 alone)
        self.fallback = live.params.unknown_target == "geometry"
        self.familiar = evaluation.scorer_familiar(live.session)
        outcomes = live.outcomes
        self.judged = outcomes is not None
        k = self.cache.num_candidates
        self.success = np.array([bool(o["success"]) for o in outcomes]) if self.judged else np.zeros(k, bool)
        self.semantic = live.alignment["semantic_ok"] if self.judged else np.zeros(k, bool)
        # grid steps at or below each distance (≤ 101 fits uint8): C(g) = {levels ≤ i} on the grid
        self.grid_levels = np.searchsorted(R_GRID32, self.cache.contact_dist.ravel(), side="right").astype(
            np.uint8).reshape(self.cache.contact_dist.shape)
        g = len(R_GRID32) + 1
        rows = (np.arange(k, dtype=np.int64) * g)[:, None]
        per_level = np.bincount((self.grid_levels + rows).ravel(), minlength=k * g).reshape(k, g)
        self.grid_counts = np.cumsum(per_level, axis=1)          # |C(g)| at R_GRID32[i] = grid_counts[:, i]
        self.clear_caches()
        for tau in self.level_taus():          # warm LiveSession's per-P_target grounding memo
            live.grounding(tau)

    @property
    def id(self) -> str:
        return self.live.id

    @property
    def category(self) -> str:
        inputs = self.live.session.manifest["inputs"]
        return inputs.get("category") or inputs.get("source", "?")

    def level_taus(self) -> list[float]:
        """One tau_s inside each interval where P_target = {S(p) > tau_s} is constant."""
        levels = self.cache.levels
        if not len(levels):
            return [0.0]
        return [float(levels[0]) - 1.0] + [float(x) for x in levels]

    def clear_caches(self) -> None:
        """Forget the per-parameter caches (contacts at one r_grip, near bits at one tau_s and delta)."""
        self._r_grip: float | None = None
        self._bits = self._count = None
        self._near_key: tuple | None = None          # (P_target level, delta) of the packed near bits

    def replica(self) -> "SessionEngine":
        """A copy sharing the read-only arrays but with caches of its own (for timing many trials)."""
        other = copy.copy(self)
        other.clear_caches()
        return other

    def _contacts(self, r_grip: float) -> tuple[np.ndarray, np.ndarray]:
        """C(g) (Eq. 5) as packed bits (K, W) uint64 and |C(g)| (K,), rebuilt when r_grip changes."""
        if r_grip != self._r_grip:
            i = grid_index(r_grip)
            if i is not None:
                inside, count = self.grid_levels <= i, self.grid_counts[:, i]
            else:
                inside = self.cache.contact_dist < r_grip
                count = np.count_nonzero(inside, axis=1)
            self._bits, self._count = pack_rows(inside), count.astype(np.int64)
            self._r_grip = r_grip
        return self._bits, self._count

    def score_sem(self, tau_s: float, delta: float, r_grip: float) -> np.ndarray:
        """Eq. (6) for every candidate (zeros when P_target is empty): |C(g) ∩ near| / |C(g)|,
        with near = {p : dist(p, P_target) < delta}, counted as popcounts of packed bits."""
        bits, count = self._contacts(r_grip)
        target_dist = self.cache.target_distance(tau_s)
        if target_dist is None:
            return np.zeros(self.cache.num_candidates)
        level = int(np.searchsorted(self.cache.levels, tau_s, side="right"))
        if (level, delta) != self._near_key:
            self._near = pack_rows((target_dist < delta)[None])[0]
            self._near_key = (level, delta)
        hits = np.bitwise_count(bits & self._near).sum(axis=1, dtype=np.int64)
        return np.divide(hits, count, out=np.zeros(self.cache.num_candidates), where=count > 0)

    def choose(self, sem: np.ndarray, w_sems, tau_s: float) -> np.ndarray:
        """g* of Eq. (9) for each w_sem — or argmax Q_geo where the session falls back
        (rank_with_fallback) — as (W,) candidate indices, −1 where no candidate is feasible."""
        w = np.asarray(w_sems, dtype=np.float64).reshape(-1, 1)
        if self.fallback and (not self.familiar or self.cache.target_distance(tau_s) is None):
            if not self.eligible.any():
                return np.full(len(w), -1)
            geo = np.where(self.eligible, self.geo, -np.inf)
            return np.full(len(w), int(np.argmax(geo)))     # first maximum = rank's stable order
        feasible = (sem > 0) & self.eligible
        if not feasible.any():
            return np.full(len(w), -1)
        final = w * sem + (1.0 - w) * self.geo                              # Eq. (8)
        masked = np.where(feasible, final, -np.inf)
        best = np.argmax(masked, axis=1)            # first maximum = ranking.rank's stable order
        first = int(np.flatnonzero(feasible)[0])
        return np.where(feasible[best], best, first)

    def verdict(self, best: int, tau_s: float) -> dict:
        """What LiveSession.verdict says for this g*, from the cached outcomes."""
        grounding = self.live.grounding(tau_s)
        if best < 0:
            return {"best": None, "failure_type": "grounding_miss", "success": False, "semantic_ok": False,
                    "grounding": grounding}
        if not self.judged:
            return {"best": int(best), "failure_type": "unjudged", "success": None, "semantic_ok": None,
                    "grounding": grounding}
        outcome = self.live.outcomes[best]
        return {"best": int(best), "success": bool(self.success[best]), "semantic_ok": bool(self.semantic[best]),
                "fingers_on_part": bool(self.live.alignment["fingers_on_part"][best]),
                "failure_type": evaluation.failure_type(outcome, bool(self.semantic[best]), bool(grounding["ok"])),
                "reason": outcome["reason"], "grounding": grounding}


@dataclass(frozen=True)
class CurvePoint:
    w_sem: float
    gsr: float
    sar: float
    hmean: float


def metrics_from(success: np.ndarray, semantic: np.ndarray) -> tuple[float, float, float]:
    """GSR, SAR (on held grasps) and H-Mean over sessions, as BatchMetrics defines them."""
    n = len(success)
    held = int(success.sum())
    gsr = held / n if n else 0.0
    sar = int((success & semantic).sum()) / held if held else 0.0
    hmean = 2 * gsr * sar / (gsr + sar) if gsr + sar > 0 else 0.0
    return gsr, sar, hmean


@dataclass(frozen=True)
class BatchResult:
    params: RankingParams
    metrics: BatchMetrics
    verdicts: list[dict]            # one per session, in the engine's order (with "session", "category", "part")
    curve: list[CurvePoint]         # GSR/SAR/H-Mean over CURVE_W_SEM at this (tau_s, delta, r_grip)


class BatchEngine:
    """What-ifs over many sessions; the curve is cached per (P_target level, delta, r_grip)."""

    def __init__(self, engines: list[SessionEngine], curve_w_sem=CURVE_W_SEM):
        self.engines = list(engines)
        self.curve_w_sem = np.asarray(curve_w_sem, dtype=np.float64)
        self._curve_key = None
        self._curve: list[CurvePoint] = []
        self._sem: list[np.ndarray] = []

    @classmethod
    def from_live(cls, sessions: list[LiveSession], **kwargs) -> "BatchEngine":
        return cls([SessionEngine(s) for s in sessions], **kwargs)

    def __len__(self) -> int:
        return len(self.engines)

    def _level_key(self, tau_s: float) -> tuple:
        return tuple(int(np.searchsorted(e.cache.levels, tau_s, side="right")) for e in self.engines)

    def evaluate(self, params: RankingParams) -> BatchResult:
        key = (self._level_key(params.tau_s), params.delta, params.r_grip)
        if key != self._curve_key:
            self._sem = [e.score_sem(params.tau_s, params.delta, params.r_grip) for e in self.engines]
            self._curve = self._curve_points(params.tau_s)
            self._curve_key = key
        verdicts = []
        for engine, sem in zip(self.engines, self._sem):
            best = int(engine.choose(sem, [params.w_sem], params.tau_s)[0])
            verdicts.append(engine.verdict(best, params.tau_s) | {"session": engine.id, "category": engine.category,
                                                                  "part": engine.live.target_part})
        return BatchResult(params, BatchMetrics.from_verdicts(verdicts), verdicts, list(self._curve))

    def _curve_points(self, tau_s: float) -> list[CurvePoint]:
        w = self.curve_w_sem
        success = np.zeros((len(w), len(self.engines)), bool)
        semantic = np.zeros_like(success)
        for j, (engine, sem) in enumerate(zip(self.engines, self._sem)):
            best = engine.choose(sem, w, tau_s)
            ok = best >= 0
            success[ok, j] = engine.success[best[ok]]
            semantic[ok, j] = engine.semantic[best[ok]]
        return [CurvePoint(float(wi), *metrics_from(success[i], semantic[i])) for i, wi in enumerate(w)]
