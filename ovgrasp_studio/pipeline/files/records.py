"""The stage records that have structure, as small frozen dataclasses (one layout each).

Each knows its own file layout: ``to_record`` writes it and ``from_record`` reads it back,
together with the older layouts that sessions on disk may still hold, so that every reader
of a record sees the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _finite_float(value) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if np.isfinite(value) else None


def _int(value) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


@dataclass(frozen=True)
class BestMask:
    """One view's entry of fuse/best_masks.json: m_v* and s_v*."""

    view: int
    mask: int | None        # index into the view's masks; None for none or a hand-made mask (negative ints
                            # of older records kept as written: they never index a mask)
    score: float | None     # s_v*, None for a view without masks
    status: str | None      # ok | below_tau | no_masks | empty_mask (None in older records)
    corrected: bool = False

    def to_record(self) -> dict:
        return {"view": self.view, "mask": self.mask, "score": self.score, "status": self.status,
                "corrected": self.corrected}

    @property
    def chosen(self) -> int | None:
        """The mask index m_v*, or None (no mask, or a hand-made one)."""
        return self.mask if self.mask is not None and self.mask >= 0 else None


@dataclass(frozen=True)
class BestMasks:
    """fuse/best_masks.json: per view m_v* and s_v*, and how fusion went.

    Written as {"views": [{view, mask, score, status, corrected}], tau_s, lift, status, reason,
    corrections}. Also read: {"views": [...]} with only some of those keys (or the mask under
    "index" / "best_mask"), a bare list of view entries, and {"chosen": [m_0, m_1, ...]}
    (FusionResult.to_record's layout).
    """

    views: tuple[BestMask, ...]
    tau_s: float | None = None
    lift: str | None = None
    status: str | None = None
    reason: str | None = None
    corrections: tuple[dict, ...] = ()

    @classmethod
    def from_fusion(cls, result) -> "BestMasks":
        """From a grounding.fusion.FusionResult (mask None for a view without one or a hand-made one)."""
        views = tuple(BestMask(view=v, mask=int(c) if c >= 0 else None,
                               score=None if not np.isfinite(s) else float(s), status=status, corrected=bool(fixed))
                      for v, (c, s, status, fixed) in enumerate(zip(result.chosen, result.view_scores,
                                                                    result.view_status, result.corrected)))
        return cls(views=views, tau_s=result.tau_s, lift=result.lift, status=result.status, reason=result.reason,
                   corrections=tuple(result.corrections))

    def to_record(self) -> dict:
        return {"views": [v.to_record() for v in self.views], "tau_s": self.tau_s, "lift": self.lift,
                "status": self.status, "reason": self.reason, "corrections": list(self.corrections)}

    @classmethod
    def from_record(cls, record) -> "BestMasks | None":
        """Any layout above; None for a record in none of them."""
        if isinstance(record, dict) and isinstance(record.get("views"), list):
            entries = record["views"]
        elif isinstance(record, list):
            entries, record = record, {}
        elif isinstance(record, dict) and isinstance(record.get("chosen"), list):
            return cls(views=tuple(BestMask(view=v, mask=_int(c), score=None, status=None)
                                   for v, c in enumerate(record["chosen"])),
                       tau_s=_finite_float(record.get("tau_s")), lift=record.get("lift"),
                       status=record.get("status"), reason=record.get("reason"))
        else:
            return None
        views = []
        for position, entry in enumerate(entries):
            if not isinstance(entry, dict):
                continue
            view = _int(entry.get("view"))
            mask = next((_int(entry[k]) for k in ("mask", "index", "best_mask") if _int(entry.get(k)) is not None),
                        None)
            views.append(BestMask(view=position if view is None else view, mask=mask,
                                  score=_finite_float(entry.get("score")), status=entry.get("status"),
                                  corrected=bool(entry.get("corrected", False))))
        corrections = record.get("corrections")
        return cls(views=tuple(views), tau_s=record.get("tau_s"), lift=record.get("lift"), status=record.get("status"),
                   reason=record.get("reason"), corrections=tuple(corrections) if isinstance(corrections, list) else ())

    def entry(self, view: int) -> BestMask | None:
        return next((v for v in self.views if v.view == view), None)

    def chosen(self, n_views: int) -> list[int | None]:
        """m_v* for views 0 .. n_views − 1 (None where the record has none)."""
        out: list[int | None] = [None] * n_views
        for v in self.views:
            if 0 <= v.view < n_views:
                out[v.view] = v.chosen
        return out


@dataclass(frozen=True, eq=False)
class MaskScores:
    """score/scores.parquet: one row per (view, mask), s_{v,k} of Eq. (2)."""

    view: np.ndarray        # (R,) int
    mask: np.ndarray        # (R,) int
    score: np.ndarray       # (R,) float64

    @classmethod
    def from_views(cls, per_view) -> "MaskScores":
        rows = {"view": [], "mask": [], "score": []}
        for v, scores in enumerate(per_view):
            rows["view"] += [v] * len(scores)
            rows["mask"] += list(range(len(scores)))
            rows["score"] += [float(x) for x in scores]
        return cls(np.asarray(rows["view"], np.int32), np.asarray(rows["mask"], np.int32),
                   np.asarray(rows["score"], np.float64))

    @classmethod
    def from_table(cls, table: dict) -> "MaskScores":
        return cls(np.asarray(table["view"]), np.asarray(table["mask"]), np.asarray(table["score"], np.float64))

    def to_table(self) -> dict:
        return {"view": np.asarray(self.view, np.int32), "mask": np.asarray(self.mask, np.int32),
                "score": np.asarray(self.score, np.float32)}

    def __len__(self) -> int:
        return len(self.score)

    def by_view(self, n_views: int) -> list[np.ndarray]:
        """Per view, its masks' scores in mask order."""
        out = []
        for v in range(n_views):
            sel = self.view == v
            order = np.argsort(self.mask[sel])
            out.append(self.score[sel][order])
        return out

    def of_view(self, view: int, count: int) -> np.ndarray:
        """(count,) s_{v,k} of ``view``'s masks; NaN for a mask without a row."""
        out = np.full(count, np.nan)
        sel = self.view == view
        for k, s in zip(self.mask[sel], self.score[sel]):
            if 0 <= k < count:
                out[int(k)] = s
        return out


@dataclass(frozen=True, eq=False)
class Correction:
    """The hand correction in force for one view: stages/corrections/<mask_file>.npy and the
    "mask_correction" annotation that recorded it."""

    view: int
    mask_file: str
    mask: np.ndarray        # (H, W) bool
    annotation: dict        # {"file", "time", "kind", "reason", "data"}

    @property
    def not_visible(self) -> bool:
        """The user said this view does not see the part (its mask file is all False)."""
        return bool(self.annotation["data"].get("not_visible", False))


def latest_mask_files(notes: list[dict]) -> dict[int, str]:
    """{view: mask file} in force after the "mask_correction" annotations ``notes`` (in order):
    the latest one per view wins; a ``revert`` annotation (no mask) drops the view's entry,
    giving it back its automatic m_v* and s_v*."""
    out: dict[int, str] = {}
    for note in notes:
        data = note["data"]
        if data.get("revert"):
            out.pop(int(data["view"]), None)
        else:
            out[int(data["view"])] = data["mask_file"]
    return out
