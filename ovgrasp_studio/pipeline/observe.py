"""The observe stage: objects on the table → a session holding what the camera saw.

Stored as plain typed files so any tool can read them (``stages/observe/``):
rgb.png, depth.npy (metres, 0 = no return), segmentation.npy / part_segmentation.npy
(ground truth), scene_points.npy / scene_colors.npy (everything the camera saw within
perception.observe.MAX_RANGE_M, world frame, not downsampled: the table included),
scene_object_id.npy / scene_part_id.npy (ground truth per point: object index, -2 table,
-1 anything else; for the judge only), observation.json (camera, object names, poses, parts),
written and read through pipeline/files (StageFiles.write_observation, .scene_cloud, .observation).
The segment_scene stage (pipeline/segment_scene.py) finds the table and the target instance in it.
"""

from __future__ import annotations


from ovgrasp_studio.pipeline.files import StageFiles
from ovgrasp_studio.session import SessionStore
from ovgrasp_studio.session.manifest import check_seed, input_hash

STAGE = "observe"


def run_observe(ctx) -> dict:
    """The graph's first stage: render a simulated object, or read a sensor cloud."""
    if ctx.source.kind == "points":
        return observe_sensor_cloud(ctx)
    from ovgrasp_studio.perception.depth_noise import SENSOR
    from ovgrasp_studio.perception.observe import observe

    objs = ctx.remember("object_models", lambda: ctx.source.object_models(ctx.session.path))
    p = ctx.params
    obs = observe(objs, seed=p.seed, n_points=None, appearance=p.appearance,
                  depth_noise=None if p.clean_depth else SENSOR.scaled(p.depth_noise_scale), scene_cloud=True)
    ctx.files.write_observation(obs, [list(o.part_names) for o in objs], scene=True)
    return {"scene_points": len(obs.cloud), "object": "+".join(o.name for o in objs)}


def observe_sensor_cloud(ctx) -> dict:
    """A real sensor's cloud, whole (segment_scene finds the table and the object in it); no
    images, no ground truth."""
    from ovgrasp_studio.perception.cloud import PointCloud
    from ovgrasp_studio.perception.io import read_cloud

    raw = read_cloud(ctx.session.inside(ctx.session.path / ctx.inputs["points_copy"]))   # no link out of the store
    raw = PointCloud(points=raw.points, colors=raw.colors, min_points=1)   # labels from a file are not ground truth
    ctx.files.write_sensor_cloud(raw, {"sensor": True, "raw_points": len(raw), "object_names": [],
                                       "part_names": []}, scene=True)
    return {"scene_points": len(raw), "raw_points": len(raw), "sensor": True}


def observe_into_session(object_name, *, seed: int = 0, n_points: int = 4096,
                         store_root=None, progress: bool = False) -> dict:
    """Render ``object_name`` (a library name, or a list of 1-4) on the table and record the
    observation and its scene segmentation in a new session (``progress``: a stage line each
    on stderr, with its time)."""
    from ovgrasp_studio.perception.depth_noise import SENSOR
    from ovgrasp_studio.perception.observe import observe
    from ovgrasp_studio.pipeline.segment_scene import STAGE as SEGMENT_STAGE, segment_into
    from ovgrasp_studio.pipeline.source import Source
    from ovgrasp_studio.progress import StageLines

    check_seed(seed)
    source = Source.library(object_name)   # unknown names fail here, before a session exists
    objs = source.object_models()
    store = SessionStore(store_root)
    inputs = {k: v for k, v in source.inputs.items() if k in ("object", "objects")} | {"seed": seed}
    params = {"n_points": n_points}
    with store.create("observation", inputs, params, label=source.label) as session:
        files = StageFiles(session)
        lines = StageLines(f"[{session.id}]", enabled=progress)
        try:
            observe_hash = input_hash(inputs, params, [o.mesh_hash for o in objs] if len(objs) > 1 else objs[0].mesh_hash)
            with lines.stage(STAGE), session.stage(STAGE, input_hash=observe_hash, params=params) as record:
                obs = observe(objs, seed=seed, n_points=None, depth_noise=SENSOR, scene_cloud=True)
                files.write_observation(obs, [list(o.part_names) for o in objs], scene=True)
            segment_hash = input_hash(SEGMENT_STAGE, observe_hash)
            with lines.stage(SEGMENT_STAGE), \
                    session.stage(SEGMENT_STAGE, input_hash=segment_hash, params=params) as seg_record:
                seg_record["summary"] = segment_into(files, seed=seed, n_points=n_points,
                                                     camera_pose=obs.camera.pose, camera=obs.camera.to_dict())
        except BaseException:
            session.finish("failed")
            raise
        session.finish()
        cloud = files.cloud()
        k = files.judged_object()
        segmentation = files.segmentation()
        return {
            "session": session.id,
            "path": str(session.path),
            "object": objs[k].name,
            "objects": [o.name for o in objs],
            "category": objs[k].category,
            "seed": seed,
            "points": len(cloud),
            "scene_points": len(obs.cloud),
            "parts": {name: int(((cloud.object_id == k) & (cloud.part_id == i)).sum())
                      for i, name in enumerate(objs[k].part_names)},
            "segmentation": {"table_z": segmentation["table_z"], "table_normal": segmentation["table_normal"],
                             "clusters": len(segmentation["clusters"]), "chosen": segmentation["chosen"],
                             "rule": segmentation["rule"], "warnings": segmentation["warnings"]},
            "image_size": list(obs.rgb.shape[1::-1]),
            "observe_ms": record["duration_ms"],
            "segment_scene_ms": seg_record["duration_ms"],
            "files": record["outputs"] + seg_record["outputs"],
        }
