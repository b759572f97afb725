"""Figures for one case: the images a report page and the failure browser show."""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.report import best_view as best_view_of
from ovgrasp_studio.report import figures


def best_view(case) -> tuple[int, str]:
    """(view, what it shows most of): the view where the asked part is most visible (best_view.py)."""
    def find():
        points, what = best_view_of.asked_points(case.live.files, case.point_scores(), case.params.tau_s)
        return best_view_of.best_view(case.views(), points), what

    return case._get(("best_view", case.params.tau_s), find)


def view_images(case, max_views: int = 6) -> list[tuple[np.ndarray, str]]:
    """The views with their SAM masks, the one that best shows the asked part first."""
    views, masks, chosen, corr = case.views(), case.masks(), case.chosen(), case.corrections()
    best, what = best_view(case)
    order = [best] + [v for v in range(len(views)) if v != best]
    out = []
    for v in order[:max_views]:
        view = views[v]
        m = masks[v].masks if v < len(masks) else np.zeros((0, *view.size), bool)
        c = chosen[v] if v < len(chosen) else None
        image = figures.view_with_masks(view.rgb, m, c, corr.get(v))
        out.append((image, f"view {v}: {len(m)} SAM masks, m_v* = {c if c is not None else '—'}"
                           + (", corrected by hand" if v in corr else "")
                           + (f"; shows {what} best" if v == best and len(views) > 1 else "")))
    return out


def target_image(case) -> tuple[np.ndarray, str]:
    """P_target through the view where the asked part is most visible."""
    views, points, scores = case.views(), case.points(), case.point_scores()
    target = scores > case.params.tau_s
    view, what = best_view(case)
    image = figures.target_points_image(views[view], points, scores, case.params.tau_s)
    return image, (f"|P_target| = {int(target.sum())} of {len(points)} points (S(p) > tau_s = "
                   f"{case.params.tau_s:g}), seen from view {view}, the one that shows {what} best")


def grasp_images(case) -> list[tuple[np.ndarray, str]]:
    from ovgrasp_studio.report.render3d import render_grasps

    obj = case.object_model()
    if obj is None or not case.top:
        return []
    images = render_grasps(obj, case.object_pose(), case.poses()[case.top], case.live.target_part)
    ranks = ", ".join(f"rank {i + 1} = candidate {k}" for i, k in enumerate(case.top))
    return [(im, f"{ranks} (view {j + 1})") for j, im in enumerate(images)]


def rollout_images(case) -> list[tuple[np.ndarray, str]]:
    out = []
    for rank, k in enumerate(case.top):
        r = case.rollout(k)
        if r is None:
            continue
        out.append((figures.rollout_plot(r), f"rollout of rank {rank + 1}, candidate {k}: {case.outcome_words(k)}"))
    return out


def case_figures(case, max_views: int = 6) -> dict[str, list[tuple[np.ndarray, str]]]:
    """Every figure of a case; a part that cannot be drawn becomes a note, not an error."""
    out: dict[str, list] = {"notes": []}
    for key, make in (("views", lambda: view_images(case, max_views)), ("target", lambda: [target_image(case)]),
                      ("grasps", lambda: grasp_images(case)), ("rollouts", lambda: rollout_images(case))):
        try:
            out[key] = make()
        except (OvgraspError, KeyError, ValueError, IndexError) as exc:
            out[key] = []
            out["notes"].append(f"{key} left out: {exc}")
    return out
