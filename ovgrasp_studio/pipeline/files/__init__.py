"""The stage files of one session, typed: one reader and one writer per stage record.

    files = StageFiles(session)          # RunContext.files, LiveSession.files, SessionData.files
    files.views(), files.masks(v), files.mask_scores(), files.best_masks(), files.poses() ...
    files.write_views(views), files.write_fusion(result), files.write_outcomes(outcomes) ...

Every stage runner, the recording, the report, the notebook widgets, the benchmark and the
tests' stand-ins read and write stage files through here, so each file's layout is stated
once (the stage modules' docstrings list the files), and older layouts that sessions on disk
may hold are read here and nowhere else (records.py). A read is cached for the life of the
object, and the writers of the records a later stage of the same run reads (cloud, target,
views, masks, mask scores, poses, kept, Q_geo, contacts, outcomes) cache the value the stage
made, as the run's memo did, so a stage reads its upstream files once. JSON records whose
round trip could change a type (best.json, verdict.json, observation.json) are read back.

Files (``stages/<stage>/``; the stage modules say what the values mean):
  observe   scene_points/scene_colors/scene_object_id/scene_part_id.npy (the whole scene cloud the
            camera saw; sessions before the scene segmentation held only the object's cloud there
            as points/colors/object_id/part_id.npy), rgb.png, depth.npy, (part_)segmentation.npy,
            observation.json, occlusion.json (bench: the cut applied to the instance's cloud)
  segment_scene  segmentation.json (plane, table_z, table_normal, clusters, chosen, rule, warnings),
            scene_labels.npy (cluster per scene point: -2 plane or below, -1 none), and the chosen
            instance's cloud every later stage reads: points/colors/object_id/part_id.npy
  parse     target.json
  views     views.npz, view_<v>.png
  segment   masks_<v>.npz
  score     scores.parquet
  fuse      point_scores.npy, point_view.npy, best_masks.json
  corrections  <mask_file>.npy, each with a "mask_correction" annotation
  generate  poses.npy, trajectory.npz (the antipodal generator's holds no steps)
  assess    q_geo.npy
  contacts  contact_dist.npy
  simulate  outcomes.json
  rank      ranking.parquet, best.json          (and rank@<variant>)
  judge     candidates.parquet, verdict.json, index_rows.json   (and judge@<variant>)
  rollouts  rollout_<k>.npz
"""

from __future__ import annotations

import re
import time
from typing import Callable

import numpy as np

from ovgrasp_studio.pipeline.files.records import (BestMask, BestMasks, Correction, MaskScores,
                                                   latest_mask_files)
from ovgrasp_studio.session import Session

__all__ = ["StageFiles", "BestMask", "BestMasks", "Correction", "MaskScores", "latest_mask_files",
           "CORRECTION_KIND", "CORRECTIONS_STAGE"]

CORRECTION_KIND = "mask_correction"       # the annotation kind of a hand correction
CORRECTIONS_STAGE = "corrections"
LABELS = ("object_id", "part_id")          # ground truth per point, where the session has it
TRAJECTORY_FIELDS = ("trajectory", "pred_original", "sigma_t", "sigma_r", "eps_t_norm", "eps_r_norm",
                     "score_r_norm", "kept", "penetration")
_ROLLOUT = re.compile(r"rollout_(\d+)\.npz$")


class StageFiles:
    """Typed, cached reads and writes of one session's stage files."""

    def __init__(self, session: Session):
        self.session = session
        self._cache: dict = {}

    def _cached(self, key, load: Callable[[], object]):
        if key not in self._cache:
            self._cache[key] = load()
        return self._cache[key]

    def _keep(self, key, value):
        self._cache[key] = value
        return value

    def forget(self, *keys) -> None:
        for key in keys:
            self._cache.pop(key, None)

    def completed(self, stage: str) -> bool:
        return self.session.stage_status(stage) == "complete"

    # --- observe ----------------------------------------------------------------------
    def write_observation(self, obs, part_names: list[list[str]], scene: bool = False) -> None:
        """A rendered observation: images, ground truth, observation.json and its cloud: the
        whole scene (``scene``: scene_*.npy, for segment_scene) or the object's cloud (points.npy)."""
        s = self.session
        s.save_png("observe", "rgb", obs.rgb)
        s.save_array("observe", "depth", obs.depth.astype(np.float32))
        s.save_array("observe", "segmentation", obs.segmentation)
        s.save_array("observe", "part_segmentation", obs.part_segmentation)
        self.write_observation_record(obs.to_record() | {
            "object_poses": np.asarray(obs.object_poses).tolist(),
            "cloud_transform": np.asarray(obs.cloud_transform).tolist(),
            "part_names": part_names, "scene_cloud": bool(scene),
        })
        if scene:
            self.write_scene_cloud(obs.cloud)
        else:
            self._write_cloud(obs.cloud)
            self._keep("cloud", obs.cloud)

    def write_sensor_cloud(self, cloud, record: dict, scene: bool = False) -> None:
        """A sensor's cloud (no images, no ground truth) and its observation.json."""
        self.write_observation_record(record | {"scene_cloud": bool(scene)})
        if scene:
            self.write_scene_cloud(cloud)
        else:
            self._write_cloud(cloud)
            self._keep("cloud", cloud)

    def write_scene_cloud(self, cloud) -> None:
        """observe/scene_*.npy: everything the camera saw (ground-truth labels where rendered)."""
        self._write_cloud(cloud, "observe", "scene_")
        self._keep("scene_cloud", cloud)

    def scene_cloud(self):
        """The whole observed scene as a PointCloud (labels: ground truth, judge only); None for
        sessions made before the scene segmentation (their observe stage holds the object alone)."""
        def load():
            if not self.session.has("observe", "scene_points.npy"):
                return None
            from ovgrasp_studio.perception.cloud import PointCloud

            labels = {name: self.session.load_array("observe", f"scene_{name}") for name in LABELS
                      if self.session.has("observe", f"scene_{name}.npy")}
            return PointCloud(points=self.session.load_array("observe", "scene_points"),
                              colors=self.session.load_array("observe", "scene_colors"), min_points=1, **labels)

        return self._cached("scene_cloud", load)

    def _write_cloud(self, cloud, stage: str = "observe", prefix: str = "") -> None:
        self.session.save_array(stage, f"{prefix}points", cloud.points)
        self.session.save_array(stage, f"{prefix}colors", cloud.colors)
        for name in LABELS:
            if getattr(cloud, name, None) is not None:
                self.session.save_array(stage, f"{prefix}{name}", getattr(cloud, name))
        self.forget("points", "colors", "cloud_stage", *LABELS)

    # --- segment_scene ----------------------------------------------------------------
    def write_segmentation(self, record: dict, scene_labels: np.ndarray | None, instance) -> None:
        """segmentation.json, scene_labels.npy and the chosen instance's cloud (``instance``: a
        PointCloud, or None to leave the observed cloud as the instance: an older session)."""
        if scene_labels is not None:
            self.session.save_array("segment_scene", "scene_labels", np.asarray(scene_labels, np.int32))
        if instance is not None:
            self._write_cloud(instance, "segment_scene")
        self.session.save_json("segment_scene", "segmentation", record)
        self.forget("segmentation", "scene_labels", "cloud_stage")
        if instance is not None:
            self._keep("cloud", instance)

    def segmentation(self) -> dict | None:
        """segmentation.json, or None for a session without a segment_scene stage."""
        def load():
            if not self.session.has("segment_scene", "segmentation.json"):
                return None
            return self.session.load_json("segment_scene", "segmentation")

        return self._cached("segmentation", load)

    def scene_labels(self) -> np.ndarray | None:
        def load():
            if not self.session.has("segment_scene", "scene_labels.npy"):
                return None
            return self.session.load_array("segment_scene", "scene_labels")

        return self._cached("scene_labels", load)

    def table_z(self) -> float | None:
        """The table height the scene segmentation fitted (None: no plane, or no such stage)."""
        record = self.segmentation()
        return None if record is None or record.get("table_z") is None else float(record["table_z"])

    def cloud_stage(self) -> str:
        """The stage holding the cloud later stages read: segment_scene's chosen instance, or
        (sessions before it, and until it ran) observe's."""
        if "cloud_stage" in self._cache:
            return self._cache["cloud_stage"]
        stage = "segment_scene" if self.session.has("segment_scene", "points.npy") else "observe"
        return self._keep("cloud_stage", stage)

    def write_observation_record(self, record: dict) -> None:
        self.session.save_json("observe", "observation", record)
        self.forget("observation")

    def write_occlusion(self, keep: np.ndarray, info: dict) -> None:
        """Keep only the points ``keep`` selects (their ground truth with them); occlusion.json."""
        stage = self.cloud_stage()
        for name in ("points", "colors") + tuple(n for n in LABELS if self.session.has(stage, f"{n}.npy")):
            self.session.save_array(stage, name, self.session.load_array(stage, name)[keep])
        self.session.save_json("observe", "occlusion", info)      # where bench readers have always looked
        self.forget("cloud", "points", "colors", *LABELS)

    def has_points(self) -> bool:
        return self.session.has(self.cloud_stage(), "points.npy")

    def points(self) -> np.ndarray:
        if "cloud" in self._cache:
            return self._cache["cloud"].points
        return self._cached("points", lambda: self.session.load_array(self.cloud_stage(), "points").astype(np.float32))

    def colors(self) -> np.ndarray:
        if "cloud" in self._cache:
            return self._cache["cloud"].colors
        return self._cached("colors", lambda: self.session.load_array(self.cloud_stage(), "colors"))

    def cloud(self):
        """The cloud every stage after segment_scene reads (the chosen instance; in older sessions
        the observed object), with its ground-truth labels where the session has them."""
        def load():
            from ovgrasp_studio.perception.cloud import PointCloud

            stage = self.cloud_stage()
            labels = {name: self.session.load_array(stage, name) for name in LABELS
                      if self.session.has(stage, f"{name}.npy")}
            return PointCloud(points=self.session.load_array(stage, "points"),
                              colors=self.session.load_array(stage, "colors"), min_points=1, **labels)

        return self._cached("cloud", load)

    def observation(self) -> dict:
        return self._cached("observation", lambda: self.session.load_json("observe", "observation"))

    def judged_object(self) -> int:
        """The scene object the chosen instance actually is: the majority ground-truth object id
        of its points (judge only; 0 for a one-object session or one without labels)."""
        pc = self.cloud()
        if pc.object_id is None:
            return 0
        ids = pc.object_id[pc.object_id >= 0]
        if len(ids) == 0:
            return 0
        values, counts = np.unique(ids, return_counts=True)
        return int(values[np.argmax(counts)])

    def part_names(self, k: int | None = None) -> list[str]:
        """Part names (ground truth) of scene object ``k`` (default: the judged object)."""
        names = self.observation()["part_names"]
        return names[self.judged_object() if k is None and len(names) > 1 else (k or 0)]

    def object_pose(self, k: int | None = None) -> np.ndarray:
        """Pose (ground truth) of scene object ``k`` (default: the judged object)."""
        poses = self.observation()["object_poses"]
        return np.asarray(poses[self.judged_object() if k is None and len(poses) > 1 else (k or 0)], dtype=np.float64)

    def camera_png(self) -> bytes | None:
        return self.session.file("observe", "rgb.png").read_bytes() if self.session.has("observe", "rgb.png") else None

    # --- parse ------------------------------------------------------------------------
    def write_target(self, record: dict) -> None:
        self.session.save_json("parse", "target", record)
        self._keep("target", record)

    def target(self, required: bool = True) -> dict | None:
        """target.json: object, part, relation, prompt (and a warning); None when absent and not required."""
        if not required and "target" not in self._cache and not self.session.has("parse", "target.json"):
            return None
        return self._cached("target", lambda: self.session.load_json("parse", "target"))

    # --- views ------------------------------------------------------------------------
    def write_views(self, views: list) -> None:
        stacked = {key: np.stack([v.to_arrays()[key] for v in views]) for key in views[0].to_arrays()}
        self.session.save_npz("views", "views", **stacked)
        for i, view in enumerate(views):
            self.session.save_png("views", f"view_{i}", view.rgb)
        self.forget("view_arrays")
        self._keep("views", views)

    def view_arrays(self) -> dict[str, np.ndarray]:
        """views.npz as stored: rgb, depth, index, K, world_to_camera, angles, stacked over views."""
        return self._cached("view_arrays", lambda: self.session.load_npz("views", "views"))

    def views(self) -> list:
        def load():
            from ovgrasp_studio.grounding.views import View

            stacked = self.view_arrays()
            return [View.from_arrays({k: v[i] for k, v in stacked.items()}) for i in range(len(stacked["index"]))]

        return self._cached("views", load)

    def n_views(self) -> int:
        """Views rendered (views.npz), else the n_views the session asked for."""
        if "views" in self._cache:
            return len(self._cache["views"])
        if self.session.has("views", "views.npz"):
            return int(len(self.view_arrays()["index"]))
        return int(self.session.manifest["params"].get("n_views", 0))

    def view_png(self, view: int) -> bytes | None:
        name = f"view_{view}.png"
        return self.session.file("views", name).read_bytes() if self.session.has("views", name) else None

    # --- segment ----------------------------------------------------------------------
    def write_masks(self, per_view: list) -> None:
        for i, masks in enumerate(per_view):
            self.session.save_npz("segment", f"masks_{i}", **masks.to_arrays())
            self._keep(("masks", i), masks)

    def masks(self, view: int):
        """masks_<v>.npz as ViewMasks. Files older than the prompts / segment fields read with no
        prompts (0 × 2) and every mask a SAM grid mask."""
        def load():
            from ovgrasp_studio.grounding.mask_sources import GRID_SEGMENT
            from ovgrasp_studio.grounding.sam.masks import ViewMasks

            a = dict(self.session.load_npz("segment", f"masks_{view}"))
            m = len(a["masks"])
            a.setdefault("predicted_iou", np.full(m, np.nan, np.float32))
            a.setdefault("stability", np.full(m, np.nan, np.float32))
            a.setdefault("prompts", np.zeros((0, 2), np.float32))
            a.setdefault("segment", np.full(m, GRID_SEGMENT, np.int32))
            return ViewMasks.from_arrays(a)

        return self._cached(("masks", view), load)

    def all_masks(self, n_views: int) -> list:
        return [self.masks(v) for v in range(n_views)]

    # --- score ------------------------------------------------------------------------
    def write_mask_scores(self, per_view) -> MaskScores:
        scores = MaskScores.from_views(per_view)
        self.session.save_table("score", "scores", scores.to_table())
        return self._keep("mask_scores", scores)

    def mask_scores(self) -> MaskScores:
        return self._cached("mask_scores", lambda: MaskScores.from_table(self.session.load_table("score", "scores")))

    # --- fuse -------------------------------------------------------------------------
    def write_fusion(self, result) -> BestMasks:
        """S(p), the view behind it, and best_masks.json from a FusionResult."""
        self.write_point_scores(result.point_score, result.source_view)
        return self.write_best_masks(BestMasks.from_fusion(result))

    def write_point_scores(self, point_score: np.ndarray, point_view: np.ndarray) -> None:
        self.session.save_array("fuse", "point_scores", np.asarray(point_score).astype(np.float32))
        self.session.save_array("fuse", "point_view", np.asarray(point_view).astype(np.int32))
        self.forget("point_scores", "point_scores32")

    def write_best_masks(self, best: BestMasks) -> BestMasks:
        self.session.save_json("fuse", "best_masks", best.to_record())
        return self._keep("best_masks", best)

    def point_scores(self, stored: bool = False) -> np.ndarray:
        """S(p) (N,) float64 (``stored``: float32, as stored), −inf where no view's chosen mask covers p."""
        raw = self._cached("point_scores32", lambda: self.session.load_array("fuse", "point_scores"))
        return raw if stored else self._cached("point_scores", lambda: raw.astype(np.float64))

    def best_masks(self) -> BestMasks | None:
        """best_masks.json in any layout it was written in; None when absent or in none of them."""
        def load():
            if not self.session.has("fuse", "best_masks.json"):
                return None
            return BestMasks.from_record(self.session.load_json("fuse", "best_masks"))

        return self._cached("best_masks", load)

    # --- corrections ------------------------------------------------------------------
    def correction_notes(self, view: int | None = None) -> list[dict]:
        """The "mask_correction" annotations, oldest first (of one view, or all)."""
        notes = self.session.annotations(CORRECTION_KIND)
        return [n for n in notes if view is None or int(n["data"]["view"]) == view]

    def corrections(self) -> dict[int, Correction]:
        """The correction in force per view (latest wins; a revert gives the view back m_v*)."""
        def load():
            notes = self.correction_notes()
            by_file = {n["data"].get("mask_file"): n for n in notes}
            return {view: Correction(view, name, np.asarray(self.correction_mask(name), bool), by_file[name])
                    for view, name in latest_mask_files(notes).items()}

        return self._cached("corrections", load)

    def correction_masks(self) -> dict[int, np.ndarray]:
        """{view: mask} of the corrections in force (the masks as stored)."""
        return {v: c.mask for v, c in self.corrections().items()}

    def correction_mask(self, mask_file: str) -> np.ndarray:
        return self.session.load_array(CORRECTIONS_STAGE, mask_file)

    def write_correction(self, view: int, mask: np.ndarray | None, details: dict, reason: str):
        """One more "mask_correction" annotation (and its mask file); ``mask=None`` records a
        revert to m_v*. Returns (annotation, mask file name or None)."""
        self.forget("corrections")
        if mask is None:
            note = self.session.add_annotation(CORRECTION_KIND, {"view": int(view), "revert": True, **details},
                                               reason=reason)
            return note, None
        name = f"view{int(view)}-{len(self.session.annotations()) + 1:04d}-{time.strftime('%Y%m%d%H%M%S', time.gmtime())}"
        self.session.save_array(CORRECTIONS_STAGE, name, mask)
        note = self.session.add_annotation(CORRECTION_KIND, {"view": int(view), "mask_file": name,
                                                             "mask_pixels": int(mask.sum()), **details}, reason=reason)
        return note, name

    # --- generate, assess, contacts ---------------------------------------------------
    def write_generation(self, poses: np.ndarray, trajectory: dict[str, np.ndarray]) -> None:
        self.session.save_array("generate", "poses", poses)
        self.session.save_npz("generate", "trajectory", **trajectory)
        self.forget("trajectory")
        self._keep("poses", poses)
        self._keep("kept", trajectory["kept"])

    def poses(self) -> np.ndarray:
        """(K, 4, 4) world hand poses."""
        return self._cached("poses", lambda: self.session.load_array("generate", "poses"))

    def has_trajectory(self) -> bool:
        return self.session.has("generate", "trajectory.npz")

    def trajectory(self) -> dict[str, np.ndarray]:
        """trajectory.npz as stored (pred_original is absent in older sessions; an antipodal
        session's holds no steps: pipeline/geometric.py lists its arrays)."""
        return self._cached("trajectory", lambda: self.session.load_npz("generate", "trajectory"))

    def generator(self) -> str | None:
        """Which generator made the candidates: "diffusion" (every session before the choice) or
        "antipodal"; None before the generate stage wrote its files."""
        if not self.has_trajectory():
            return None
        traj = self.trajectory()
        return str(traj["generator"]) if "generator" in traj else "diffusion"

    def has_denoising_steps(self) -> bool:
        """Whether trajectory.npz holds a denoising trajectory to show (the antipodal baseline has none)."""
        return self.has_trajectory() and "trajectory" in self.trajectory()

    def kept(self) -> np.ndarray:
        """(K,) bool: the candidates the collision filter kept."""
        return self._cached("kept", lambda: self.trajectory()["kept"].astype(bool))

    def write_q_geo(self, q: np.ndarray) -> None:
        self.session.save_array("assess", "q_geo", q.astype(np.float32))
        self._keep("q_geo", q)

    def q_geo(self) -> np.ndarray:
        return self._cached("q_geo", lambda: self.session.load_array("assess", "q_geo").astype(np.float64))

    def write_contacts(self, dist: np.ndarray) -> np.ndarray:
        """Stored as float16 (~3e-5 m steps at r_grip); returns and keeps what was stored, so a
        ranking in this run and a later re-ranking see the same C(g) to the last point."""
        stored = dist.astype(np.float16)
        self.session.save_array("contacts", "contact_dist", stored)
        return self._keep("contact_dist", stored.astype(np.float32))

    def contacts(self) -> np.ndarray:
        """(K, N) float32 distance from each cloud point to each candidate's finger surface."""
        return self._cached("contact_dist",
                            lambda: self.session.load_array("contacts", "contact_dist").astype(np.float32))

    # --- simulate ---------------------------------------------------------------------
    def write_outcomes(self, outcomes: list[dict]) -> None:
        self.session.save_json("simulate", "outcomes", outcomes)
        self._keep("outcomes", outcomes)

    def outcomes(self) -> list[dict] | None:
        """One TrialOutcome record per candidate; None when the simulate stage did not complete
        (skipped for a sensor cloud, never ran)."""
        if "outcomes" in self._cache:
            return self._cache["outcomes"]
        if not self.completed("simulate") or not self.session.has("simulate", "outcomes.json"):
            return None
        return self._cached("outcomes", lambda: self.session.load_json("simulate", "outcomes"))

    # --- rank, judge (the session's stages and each variant's rank@<v>, judge@<v>) -----
    def write_ranking(self, stage: str, ranking) -> dict:
        """ranking.parquet and best.json of a ranking.Ranking; returns the best.json record."""
        rows = ranking.table()
        self.session.save_table(stage, "ranking", {
            "idx": np.array([r["idx"] for r in rows]),
            "rank": np.array([-1 if r["rank"] is None else r["rank"] for r in rows]),
            "score_final": np.array([r["score_final"] for r in rows]), "score_sem": np.array([r["score_sem"] for r in rows]),
            "score_geo": np.array([r["score_geo"] for r in rows]), "contacts": np.array([r["contacts"] for r in rows]),
        })
        best = ranking.best
        record = {"best": best, "failure": ranking.failure, "target_size": ranking.target_size,
                  "ranked": int(len(ranking.order)), "params": ranking.params.to_dict(), "mode": ranking.mode,
                  "note": ranking.note}
        if best is not None:
            record |= {"score_final": float(ranking.score_final[best]), "score_sem": float(ranking.score_sem[best]),
                       "score_geo": float(ranking.score_geo[best])}
        self.session.save_json(stage, "best", record)
        self.forget(("ranking", stage), ("best", stage))
        return record

    def ranking(self, stage: str = "rank") -> dict[str, np.ndarray]:
        """ranking.parquet: idx, rank (−1 = discarded), score_final/sem/geo, contacts."""
        return self._cached(("ranking", stage), lambda: self.session.load_table(stage, "ranking"))

    def best(self, stage: str = "rank") -> dict:
        return self._cached(("best", stage), lambda: self.session.load_json(stage, "best"))

    def ranked_order(self, stage: str = "rank") -> list[int] | None:
        """The ranked candidates, best first; None when the stage did not complete."""
        if not self.completed(stage) or not self.session.has(stage, "ranking.parquet"):
            return None
        table = self.ranking(stage)
        rank, idx = np.asarray(table["rank"]), np.asarray(table["idx"])
        keep = rank >= 0
        return [int(i) for i in idx[keep][np.argsort(rank[keep], kind="stable")]]

    def write_judgement(self, stage: str, columns: dict, verdict: dict) -> None:
        self.session.save_table(stage, "candidates", columns)
        self.session.save_json(stage, "verdict", verdict)
        self.forget(("candidates", stage), ("verdict", stage))

    def write_index_rows(self, rows: list[dict]) -> None:
        self.session.save_json("judge", "index_rows", rows)

    def judged(self, stage: str = "judge") -> dict[str, np.ndarray]:
        """candidates.parquet: per candidate success, reason, semantic_ok, ..., failure_type."""
        return self._cached(("candidates", stage), lambda: self.session.load_table(stage, "candidates"))

    def verdict(self, stage: str = "judge") -> dict | None:
        """verdict.json, or None when the stage holds none."""
        if not self.session.has(stage, "verdict.json"):
            return None
        return self._cached(("verdict", stage), lambda: self.session.load_json(stage, "verdict"))

    # --- rollouts ---------------------------------------------------------------------
    def write_rollout(self, k: int, rollout) -> None:
        self.session.save_npz("rollouts", f"rollout_{k}", times=rollout.times, hand_poses=rollout.hand_poses,
                              object_poses=rollout.object_poses, width=rollout.width)

    def has_rollout(self, k: int) -> bool:
        return self.session.has("rollouts", f"rollout_{k}.npz")

    def rollout(self, k: int) -> dict[str, np.ndarray] | None:
        """rollout_<k>.npz: times, hand_poses, object_poses, width; None when not stored."""
        return self.session.load_npz("rollouts", f"rollout_{k}") if self.has_rollout(k) else None

    def rollout_candidates(self) -> list[int]:
        """The candidates with a stored rollout, in index order."""
        folder = self.session.stage_dir("rollouts")
        if not folder.exists():
            return []
        return sorted(int(m.group(1)) for p in folder.glob("rollout_*.npz") if (m := _ROLLOUT.match(p.name)))
