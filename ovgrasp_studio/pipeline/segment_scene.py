"""The segment_scene stage: the method finds the table and the target instance in what it saw.

Files (``stages/segment_scene/``, through pipeline/files):
  segmentation.json   plane [a, b, c, d] (n.x + d = 0, n the unit normal towards the camera),
                      table_z, table_normal, plane_inliers, plane_sigma_m, clusters [{points,
                      centroid, extent, height_m}], chosen, rule, warnings, relation, n_points
  scene_labels.npy    (N_scene,) int32 per observe/scene_points.npy: -2 plane (or below it),
                      -1 in no cluster, k the cluster
  points/colors/object_id/part_id.npy   the chosen instance, farthest-point sampled to n_points:
                      the cloud every later stage reads (object_id / part_id: ground truth, kept
                      for the judge only)

The rule is perception/segment_scene.py's (plane fit, removal, DBSCAN, pick); nothing of it reads
ground truth. Where several objects may stand there, the instruction's object word picks first
(grounding/naming.py scores each cluster with the session's scorer: the best one, or with a
relation the namesakes the relation then chooses among). table_z and the table normal come from
the fit, so the generator's table filter uses the fitted table for library objects, user meshes
and sensor clouds alike. A session made
before this stage (its observe stage holds the object's cloud alone) gets a record saying so and
keeps that cloud; its table_z is then unknown (None).
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError, OvgraspError

STAGE = "segment_scene"


def _target(ctx):
    """The instruction as the session's parser reads it (None without one)."""
    instruction = ctx.inputs.get("instruction")
    return ctx.models.parser().parse(instruction) if instruction else None


def names_matter(ctx) -> bool:
    """Several objects may stand there: a scene of library objects, or a sensor cloud. (A single
    object's fragments are never told apart by name: merge_fragments joins them.)"""
    inputs = ctx.inputs or {}
    return inputs.get("source") == "points" or len(inputs.get("objects") or []) > 1


def naming_inputs(ctx) -> dict | None:
    """The scorer enters segment_scene's hash only where it may pick the instance by name, so every
    single-object session keeps the hash it had before naming existed."""
    if not names_matter(ctx):
        return None
    return {"naming_scorer": ctx.params.scorer, "naming_checkpoint": ctx.params.scorer_checkpoint}


def _namer(ctx, target):
    """name_scores bound to the session's scorer and ``target``'s object word, or None (one
    object, or an instruction that names no object: "grasp the handle")."""
    from ovgrasp_studio.grounding.instruction import GENERIC_OBJECT
    from ovgrasp_studio.grounding.naming import name_scores

    if not names_matter(ctx) or target is None or target.object == GENERIC_OBJECT:
        return None
    scorer = ctx.models.scorer(ctx.params)
    return lambda clusters: name_scores(scorer, target.object, clusters)


BORDER_PX = 2


def touches_border(points: np.ndarray, camera: dict | None) -> int:
    """How many of ``points`` project within BORDER_PX of the image border (0 without a camera)."""
    if not camera:
        return 0
    from ovgrasp_studio.perception.camera import Camera

    cam = Camera.from_dict(camera)
    uv, _ = cam.project(points)
    w, h = cam.intrinsics.size
    near = (uv[:, 0] < BORDER_PX) | (uv[:, 1] < BORDER_PX) | (uv[:, 0] > w - 1 - BORDER_PX) | (uv[:, 1] > h - 1 - BORDER_PX)
    return int(near.sum())


def cut_instance(scene, seg, *, seed: int, n_points: int):
    """The chosen instance's points of ``scene`` (a PointCloud, labels riding along), downsampled
    by farthest-point sampling to ``n_points``: the cloud every later stage sees."""
    from ovgrasp_studio.perception.downsample import farthest_point_sample

    instance = scene.subset(seg.chosen_mask(), min_points=1)
    sample_ss = np.random.SeedSequence(seed).spawn(5)[3]          # observe's sampling stream, as before
    return farthest_point_sample(instance, min(int(n_points), len(instance)), rng=np.random.default_rng(sample_ss))


def segment_into(files, *, seed: int, n_points: int, relation: str | None = None, camera_pose=None,
                 sensor: bool = False, camera: dict | None = None, namer=None) -> dict:
    """Segment ``files``' scene cloud and write the stage's files; returns the stage summary.
    ``camera``: observation.json's camera record (for the image-border check), when rendered."""
    from ovgrasp_studio.perception.segment_scene import segment_scene

    scene = files.scene_cloud()
    if scene is None:
        record = {"legacy": True, "plane": None, "table_z": None, "table_normal": None, "clusters": [],
                  "chosen": None, "rule": "none: this session's observation holds the object alone (made "
                  "before the scene segmentation)", "warnings": ["no scene cloud: the observed cloud is kept "
                                                                 "as the instance and the table height is unknown"]}
        files.write_segmentation(record, None, None)
        return {"legacy": True}
    try:
        seg = segment_scene(scene.points, relation=relation, camera_pose=camera_pose, seed=seed,
                            require_plane=not sensor, colors=scene.colors, namer=namer)
    except InvalidInputError as exc:          # the session records what was (not) found
        files.write_segmentation({"plane": None, "table_z": None, "table_normal": None, "clusters": [],
                                  "chosen": None, "rule": "none", "warnings": [exc.message],
                                  "relation": relation, "scene_points": int(len(scene)), "n_points": 0}, None, None)
        raise
    record = seg.to_record() | {"relation": relation, "scene_points": int(len(scene))}
    if seg.chosen is None:
        files.write_segmentation(record | {"n_points": 0}, seg.labels, None)
        raise OvgraspError("the table holds nothing the method could segment: "
                           + "; ".join(seg.warnings or ["no cluster above the plane"]),
                           hint="aim the camera at the objects on the table (the segmentation stage "
                                "records the plane it found)")
    border = touches_border(scene.points[seg.chosen_mask()], camera)
    if border:
        seg.warnings.append(f"the chosen instance touches the image border ({border} of its points within "
                            f"{BORDER_PX} px of it): part of the object may be out of view")
        record["warnings"] = list(seg.warnings)
    instance = cut_instance(scene, seg, seed=seed, n_points=n_points)
    n = len(instance)
    files.write_segmentation(record | {"n_points": n}, seg.labels, instance)
    return {"table_z": seg.table_z, "clusters": len(seg.clusters), "chosen": seg.chosen, "points": n,
            "rule": seg.rule, "warnings": seg.warnings}


def run_segment_scene(ctx) -> dict:
    observation = ctx.files.observation()
    camera = observation.get("camera")
    target = _target(ctx)
    return segment_into(ctx.files, seed=ctx.params.seed, n_points=ctx.params.n_points,
                        relation=None if target is None else target.relation,
                        camera_pose=None if camera is None else np.asarray(camera["pose"], np.float64),
                        sensor=ctx.source.kind == "points", camera=camera, namer=_namer(ctx, target))
