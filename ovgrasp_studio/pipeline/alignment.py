"""Is a held grasp on the asked-for part? The semantic check behind SAR (Sec. IV-B).

The paper counts a physically successful grasp as semantically aligned when "its contact
points fall within the ground-truth semantic mask or within a distance threshold
(delta = 2 cm) of the target part surface". Each trial stores, per finger, the object-frame
centre of pressure of its contacts after closing (TrialOutcome.finger_points); both must lie
within SAR_DELTA_M of the target part's mesh surface (distance 0 on the part itself).

The stricter reading is kept beside it as ``fingers_on_part``: the mesh face under each
finger's contact carries the target part's label. Outcomes written before contact positions
were stored (legacy sessions) are judged by that strict rule for both.
"""

from __future__ import annotations

import numpy as np

SAR_DELTA_M = 0.02     # Sec. IV-B: delta = 2 cm to the ground-truth part surface


def fingers_on_part(outcome: dict, target_part: str | None) -> bool:
    """Every touching finger's contact lies on a face labelled target_part (any part if None)."""
    touched = [p for p in outcome["finger_parts"] if p is not None]
    return bool(touched) and (target_part is None or all(p == target_part for p in touched))


def _touched_points(outcome: dict) -> list | None:
    """Contact positions of the touching fingers, or None when the record has none (legacy)."""
    points = outcome.get("finger_points") or (None, None)
    touched = [pt for part, pt in zip(outcome["finger_parts"], points) if part is not None]
    return None if not touched or any(pt is None for pt in touched) else touched


def distance_text(dist, part: str) -> str | None:
    """"0.1 / 2.3 cm from the handle" for a verdict's contact_dist_m (None when nothing was measured)."""
    if not dist or all(d is None for d in dist):
        return None
    return " / ".join("–" if d is None else f"{d * 100:.1f}" for d in dist) + f" cm from the {part}"


class PartAlignment:
    """Judges outcomes of one object against one target part (object frame, metres)."""

    def __init__(self, obj, target_part: str | None, delta: float = SAR_DELTA_M):
        self.target_part = target_part
        self.delta = float(delta)
        known = obj is not None and target_part is not None and target_part in obj.part_names
        self._part_mesh = obj.part_mesh(target_part) if known else None

    def distances(self, outcomes: list[dict]) -> np.ndarray:
        """(K, 2) distance of each finger's contact to the target part's surface; NaN where the
        finger touched nothing, the record has no positions, or there is no part to measure to."""
        out = np.full((len(outcomes), 2), np.nan)
        if self._part_mesh is None:
            return out
        rows, cols, points = [], [], []
        for k, o in enumerate(outcomes):
            for side, (part, pt) in enumerate(zip(o["finger_parts"], o.get("finger_points") or (None, None))):
                if part is not None and pt is not None:
                    rows.append(k), cols.append(side), points.append(pt)
        if points:
            import trimesh

            _, dist, _ = trimesh.proximity.closest_point(self._part_mesh, np.asarray(points, np.float64))
            out[rows, cols] = dist
        return out

    def judge(self, outcomes: list[dict]) -> tuple[np.ndarray, np.ndarray]:
        """((K,) bool aligned by the paper's rule (the strict rule for legacy records), distances())."""
        dist = self.distances(outcomes)
        ok = np.zeros(len(outcomes), bool)
        for k, o in enumerate(outcomes):
            if self._part_mesh is None or _touched_points(o) is None:     # no part, or a legacy record
                ok[k] = fingers_on_part(o, self.target_part)
            else:
                touched = [s for s, part in enumerate(o["finger_parts"]) if part is not None]
                ok[k] = bool(np.all(dist[k, touched] <= self.delta))
        return ok, dist
