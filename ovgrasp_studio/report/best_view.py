"""The view that best shows the asked part: the one whose image holds the most pixels of it.

A view's pixel → point map (grounding.views.View.index) already knows what the z-buffer let
through, so a pixel counts only where the part is really seen, not merely in front of the
camera (projecting points counted the hidden side too, and view 0 won every tie). The part
is the ground truth's where the session has it, else P_target = {S(p) > tau_s}, else the
whole object.
"""

from __future__ import annotations

import numpy as np


def asked_points(files, point_scores: np.ndarray | None = None, tau_s: float | None = None) -> tuple[np.ndarray, str]:
    """(bool per cloud point, what it is): the asked part's points, as well as the session knows them."""
    cloud = files.cloud()
    n = len(cloud.points)
    target = files.target(required=False) or {}
    part = target.get("part")
    if cloud.part_id is not None and part is not None and part in files.part_names():
        on_part = np.asarray(cloud.part_id) == files.part_names().index(part)
        if cloud.object_id is not None:
            on_part &= np.asarray(cloud.object_id) == files.judged_object()
        if on_part.any():
            return on_part, f"the {part}"
    if point_scores is not None and tau_s is not None:
        in_target = np.asarray(point_scores) > tau_s
        if in_target.any():
            return in_target, "P_target"
    return np.ones(n, bool), "the object"


def pixels_of(views, points: np.ndarray) -> list[int]:
    """Per view, how many pixels show one of ``points`` (a bool per cloud point)."""
    points = np.asarray(points, bool)
    out = []
    for view in views:
        index = view.index[view.index >= 0]
        index = index[index < len(points)]
        out.append(int(np.count_nonzero(points[index])))
    return out


def best_view(views, points: np.ndarray) -> int:
    """The view with the most pixels of ``points`` (the lowest index on a tie; 0 without views)."""
    counts = pixels_of(views, points)
    return int(np.argmax(counts)) if counts else 0
