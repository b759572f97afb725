"""The recording's layout, stated before anything is logged (Rerun's examples do the same).

    ┌──────────────────────────────┬────────────────────────────┐
    │ 3D tabs: Scene (S(p),        │ grid: camera + per-view    │
    │ P_target, denoising          │ image, SAM masks, m_v*     │
    │ candidates, ranked grasps,   ├────────────────────────────┤
    │ g*) | scene segmentation |   │ tabs: ranked-grasp table | │
    │ rollouts | variants          │                            │
    │                              │ variant tables | log       │
    ├──────────┬───────────────────┴──────┬─────────────────────┤
    │ summary  │ noise levels (denoise)   │ prediction norms    │
    └──────────┴──────────────────────────┴─────────────────────┘

A session without denoising steps (the antipodal baseline) opens on the rank timeline, and its
two plots give way to one panel saying "no denoising steps: antipodal generator".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import rerun.blueprint as rrb
from rerun.blueprint.archetypes import DataframeQuery

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.recording.data import SessionData
from ovgrasp_studio.recording.log_generation import GENERATION_NOTE
from ovgrasp_studio.recording.log_ranking import RankingPaths
from ovgrasp_studio.recording.log_ranking import TIMELINE as TABLE_TIMELINE
from ovgrasp_studio.recording.log_rollouts import rollout_candidates, rollout_root

EYE_DIRECTION = np.array([np.cos(np.deg2rad(-60)) * np.cos(np.deg2rad(35)),
                          np.sin(np.deg2rad(-60)) * np.cos(np.deg2rad(35)), np.sin(np.deg2rad(35))])


@dataclass(frozen=True)
class Layout:
    """What the session holds, decided from its files before logging starts."""

    n_views: int = 0
    has_camera: bool = False
    has_scores: bool = False
    rollouts: tuple[int, ...] = ()
    variants: tuple[tuple[str, RankingPaths], ...] = ()
    eye: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None   # (position, target)
    initial_timeline: str = "denoise_step"
    rollout_names: dict = field(default_factory=dict)
    has_segmentation: bool = False
    has_steps: bool = True            # False: the generator had no denoising steps to plot


def plan_layout(data: SessionData, ranked_order: list[int] | None = None) -> Layout:
    s = data.session
    eye = None
    if data.files.has_points():
        points = data.files.points()
        centre = points.mean(axis=0)
        radius = float(np.linalg.norm(points - centre, axis=1).max())
        distance = max(3.2 * radius, 0.25)
        eye = (tuple(float(x) for x in centre + distance * EYE_DIRECTION), tuple(float(x) for x in centre))
    has_views = s.stage_status("views") == "complete" and s.has("views", "views.npz")
    steps = _has_steps(data)
    rollouts = tuple(rollout_candidates(data, ranked_order)) if s.stage_status("rollouts") == "complete" else ()
    variants = tuple((name, RankingPaths.variant(name, info)) for name, info in data.variants().items())
    return Layout(n_views=data.files.n_views() if has_views else 0,
                  has_camera=s.has("observe", "rgb.png") and data.inputs.get("source") != "points",
                  has_scores=s.stage_status("fuse") == "complete" and s.has("fuse", "point_scores.npy"),
                  rollouts=rollouts, variants=variants, eye=eye,
                  has_segmentation=s.stage_status("segment_scene") == "complete" and s.has("segment_scene", "scene_labels.npy"),
                  initial_timeline="denoise_step" if s.has("generate", "trajectory.npz") and steps else "rank",
                  has_steps=steps,
                  rollout_names={k: f"Rollout: grasp {k}" + (f" (rank {ranked_order.index(k) + 1})"
                                                            if ranked_order and k in ranked_order else "")
                                 for k in rollouts})


def _has_steps(data: SessionData) -> bool:
    """False only for a readable trajectory.npz without steps (a damaged one is the logger's to note)."""
    try:
        return not data.files.has_trajectory() or data.files.has_denoising_steps()
    except OvgraspError:
        return True


ROLLOUT_ZOOM_OUT = 1.8     # the hand is ~20 cm wide and lifts the object 10 cm: step back


def _eye(layout: Layout, zoom_out: float = 1.0) -> rrb.EyeControls3D | None:
    if layout.eye is None:
        return None
    position, target = np.asarray(layout.eye[0]), np.asarray(layout.eye[1])
    return rrb.EyeControls3D(position=target + zoom_out * (position - target), look_target=target,
                             eye_up=(0.0, 0.0, 1.0))


def scene_view(layout: Layout) -> rrb.Spatial3DView:
    # S(p) and the RGB cloud share positions: show S(p) and keep the RGB cloud one click away.
    overrides = {"/world/cloud": rrb.EntityBehavior(visible=False)} if layout.has_scores else None
    return rrb.Spatial3DView(name="Scene: S(p), P_target, candidates, ranked grasps, g*", origin="/world",
                             contents=["+ /world/**", "- /world/rollouts/**", "- /world/variants/**",
                                       "- /world/segmentation/**"],
                             overrides=overrides, eye_controls=_eye(layout))


def rollout_view(layout: Layout, candidate: int) -> rrb.Spatial3DView:
    return rrb.Spatial3DView(name=layout.rollout_names.get(candidate, f"Rollout: grasp {candidate}"), origin="/world",
                             contents=[f"+ {rollout_root(candidate)}/**", "+ /world/table"],
                             eye_controls=_eye(layout, ROLLOUT_ZOOM_OUT))


def segmentation_view(layout: Layout) -> rrb.Spatial3DView:
    """segment_scene: the fitted plane's points, the clusters, the chosen instance (the whole scene)."""
    return rrb.Spatial3DView(name="Scene segmentation: plane, clusters, chosen instance", origin="/world",
                             contents=["+ /world/segmentation/**", "+ /world/table"],
                             eye_controls=_eye(layout, SEGMENTATION_ZOOM_OUT))


SEGMENTATION_ZOOM_OUT = 3.0   # the scene is wider than the instance


def variant_view(layout: Layout, name: str, paths: RankingPaths) -> rrb.Spatial3DView:
    root = paths.grasps.rsplit("/", 1)[0]
    return rrb.Spatial3DView(name=f"Variant {name}", origin="/world",
                             contents=["+ /world/grounding/scores", f"+ {root}/**", "+ /world/table"],
                             eye_controls=_eye(layout))


def image_grid(layout: Layout) -> rrb.Grid:
    views = [rrb.Spatial2DView(name="Camera (observe)", origin="/camera")] if layout.has_camera else []
    views += [rrb.Spatial2DView(name=f"View {v}", origin=f"/views/{v}") for v in range(layout.n_views)]
    if not views:
        views = [rrb.TextDocumentView(name="No views", origin="/info/summary")]
    return rrb.Grid(*views, grid_columns=max(1, math.ceil(math.sqrt(len(views)))))


def ranking_table(name: str, entity: str) -> rrb.DataframeView:
    return rrb.DataframeView(name=name, origin=entity, query=DataframeQuery(timeline=TABLE_TIMELINE))


def tables(layout: Layout) -> rrb.Tabs:
    views = [ranking_table("Ranked grasps", RankingPaths.main().table)]
    views += [ranking_table(f"Variant {name}", paths.table) for name, paths in layout.variants]
    views.append(rrb.TextLogView(name="Recording log", origin="/info/log"))
    return rrb.Tabs(*views, active_tab=0)


def build_blueprint(layout: Layout) -> rrb.Blueprint:
    segmentation = (segmentation_view(layout),) if layout.has_segmentation else ()
    spatial = rrb.Tabs(scene_view(layout), *segmentation, *(rollout_view(layout, k) for k in layout.rollouts),
                       *(variant_view(layout, name, paths) for name, paths in layout.variants), active_tab=0)
    top = rrb.Horizontal(spatial, rrb.Vertical(image_grid(layout), tables(layout), row_shares=[3, 2]),
                         column_shares=[3, 2])
    plots = ((rrb.TimeSeriesView(name="Noise levels σ_t, σ_r", origin="/plots/noise"),
              rrb.TimeSeriesView(name="Prediction norms (mean over K)", origin="/plots/norms")) if layout.has_steps
             else (rrb.TextDocumentView(name="Generation: no denoising steps", origin=GENERATION_NOTE),))
    bottom = rrb.Horizontal(
        rrb.TextDocumentView(name="Summary: instruction, target, parameters, verdict", origin="/info/summary"),
        *plots, column_shares=[2, 1.5, 1.5][:1 + len(plots)])
    return rrb.Blueprint(rrb.Vertical(top, bottom, row_shares=[3, 1.4]),
                         rrb.TimePanel(timeline=layout.initial_timeline, state="collapsed"),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))
