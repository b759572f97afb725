"""Intervals and paired tests that respect how the trials were drawn (benchmark v2, issue 18).

Trials of one object instance are not independent (same shape, often the same failure), so
both the intervals and the tests resample whole instances:

- ``cluster_bootstrap``: GSR, SAR (aligned among held) and their H-Mean with 95 % percentile
  intervals, resampling the object instances with replacement (the trials of a drawn instance
  come along together);
- ``paired_sign_flip``: ours vs another method on the same trials; per instance the summed
  difference of a per-trial indicator, then an exact-by-Monte-Carlo sign-flip test (under the
  null the two methods are exchangeable within each instance, so each instance's sum is as
  likely negated).

SAR's rules (pipeline/alignment.py measures each finger's distance to the asked part's
surface): ``strict`` = both contacts within STRICT_M (5 mm) of the part's own faces, the
primary figure; ``paper`` = both within the paper's delta = 2 cm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STRICT_M = 0.005
PAPER_M = 0.02


def aligned(contact_dist_m, rule: str = "strict") -> bool:
    """Both finger contacts within the rule's distance of the asked part (None: not measured)."""
    if contact_dist_m is None:
        return False
    d = np.asarray(contact_dist_m, dtype=np.float64)
    limit = {"strict": STRICT_M, "paper": PAPER_M}[rule]
    return bool(d.size == 2 and np.all(np.isfinite(d)) and np.all(d <= limit))


def _rates(held: np.ndarray, on_part: np.ndarray) -> tuple[float, float, float]:
    n, h = len(held), int(held.sum())
    gsr = h / n if n else 0.0
    sar = int((held & on_part).sum()) / h if h else 0.0
    hmean = 2 * gsr * sar / (gsr + sar) if gsr + sar else 0.0
    return gsr, sar, hmean


@dataclass(frozen=True)
class Interval:
    value: float
    low: float
    high: float

    def to_dict(self) -> dict:
        return {"value": round(self.value, 4), "ci95": [round(self.low, 4), round(self.high, 4)]}


def cluster_bootstrap(held, on_part, clusters, *, n_boot: int = 2000, seed: int = 0) -> dict[str, Interval]:
    """{"gsr", "sar", "hmean"} with 95 % intervals; ``on_part`` counts only where ``held``."""
    held = np.asarray(held, dtype=bool)
    on_part = np.asarray(on_part, dtype=bool)
    clusters = np.asarray(clusters)
    point = _rates(held, on_part)
    ids, inverse = np.unique(clusters, return_inverse=True)
    # per instance: trials, held, held on part; a resample sums the drawn instances' counts
    counts = np.zeros((len(ids), 3))
    np.add.at(counts, inverse, np.stack([np.ones(len(held)), held, held & on_part], axis=1))
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(ids), size=(n_boot, len(ids)))
    totals = counts[draws].sum(axis=1)                             # (B, 3)
    gsr = totals[:, 1] / np.maximum(totals[:, 0], 1)
    sar = np.divide(totals[:, 2], totals[:, 1], out=np.zeros(n_boot), where=totals[:, 1] > 0)
    hmean = np.divide(2 * gsr * sar, gsr + sar, out=np.zeros(n_boot), where=(gsr + sar) > 0)
    out = {}
    for name, value, boot in (("gsr", point[0], gsr), ("sar", point[1], sar), ("hmean", point[2], hmean)):
        lo, hi = np.percentile(boot, [2.5, 97.5])
        out[name] = Interval(float(value), float(lo), float(hi))
    return out


def paired_sign_flip(ours, other, clusters, *, n_perm: int = 20000, seed: int = 0) -> dict:
    """Two-sided p of "ours and other do equally well" on paired 0/1 (or real) per-trial outcomes."""
    a, b = np.asarray(ours, dtype=np.float64), np.asarray(other, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired outcomes differ in length: {a.shape} vs {b.shape}")
    ids, inverse = np.unique(np.asarray(clusters), return_inverse=True)
    per = np.zeros(len(ids))
    np.add.at(per, inverse, a - b)
    observed = float(per.sum())
    out = {"n": int(len(a)), "instances": int(len(ids)), "mean_diff": float(np.mean(a - b)) if len(a) else None}
    if not np.any(per):
        return out | {"p": 1.0, "note": "no instance differs"}
    rng = np.random.default_rng(seed)
    signs = rng.choice((-1.0, 1.0), size=(n_perm, len(ids)))
    null = (signs * per).sum(axis=1)
    p = (1 + int(np.count_nonzero(np.abs(null) >= abs(observed) - 1e-12))) / (n_perm + 1)
    return out | {"p": float(p), "note": None}
