"""The observe stage: a library object on the table → a session holding what the camera saw.

Stored as plain typed files so any tool can read them (``stages/observe/``):
rgb.png, depth.npy (metres, 0 = no return), segmentation.npy / part_segmentation.npy
(ground truth), points.npy / colors.npy (the downsampled cloud, world frame), object_id.npy /
part_id.npy (ground truth per point), observation.json (camera, object names, poses, parts),
written and read through pipeline/files (StageFiles.write_observation, .cloud, .observation).
"""

from __future__ import annotations

import numpy as np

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

    obj = ctx.remember("object_model", lambda: ctx.source.object_model(ctx.session.path))
    p = ctx.params
    obs = observe([obj], seed=p.seed, n_points=p.n_points, appearance=p.appearance,
                  depth_noise=None if p.clean_depth else SENSOR)
    ctx.files.write_observation(obs, [list(obj.part_names)])
    return {"points": len(obs.cloud), "object": obj.name}


def observe_sensor_cloud(ctx) -> dict:
    """A real sensor's cloud: downsampled as a render would be; no images, no ground truth."""
    from ovgrasp_studio.perception.cloud import PointCloud
    from ovgrasp_studio.perception.downsample import farthest_point_sample
    from ovgrasp_studio.perception.io import read_cloud

    raw = read_cloud(ctx.session.inside(ctx.session.path / ctx.inputs["points_copy"]))   # no link out of the store
    raw = PointCloud(points=raw.points, colors=raw.colors)          # labels from a file are not ground truth
    n = min(ctx.params.n_points, len(raw))
    cloud = farthest_point_sample(raw, n, rng=np.random.default_rng(ctx.params.seed))
    ctx.files.write_sensor_cloud(cloud, {"sensor": True, "raw_points": len(raw), "n_points": n,
                                         "object_names": [], "part_names": []})
    return {"points": n, "raw_points": len(raw), "sensor": True}


def observe_into_session(object_name: str, *, seed: int = 0, n_points: int = 4096,
                         store_root=None) -> dict:
    """Render ``object_name`` on the table and record the observation in a new session."""
    from ovgrasp_studio.objects.library import load_object
    from ovgrasp_studio.perception.depth_noise import SENSOR
    from ovgrasp_studio.perception.observe import observe

    check_seed(seed)
    obj = load_object(object_name)  # unknown names fail here, before a session exists
    store = SessionStore(store_root)
    inputs = {"object": obj.name, "seed": seed}
    params = {"n_points": n_points}
    with store.create("observation", inputs, params, label=obj.name) as session:
        try:
            with session.stage(STAGE, input_hash=input_hash(inputs, params, obj.mesh_hash), params=params) as record:
                obs = observe([obj], seed=seed, n_points=n_points, depth_noise=SENSOR)
                StageFiles(session).write_observation(obs, [list(obj.part_names)])
        except BaseException:
            session.finish("failed")
            raise
        session.finish()
        cloud = obs.cloud
        return {
            "session": session.id,
            "path": str(session.path),
            "object": obj.name,
            "category": obj.category,
            "seed": seed,
            "points": len(cloud),
            "parts": {name: int((cloud.part_id == i).sum()) for i, name in enumerate(obj.part_names)},
            "image_size": list(obs.rgb.shape[1::-1]),
            "observe_ms": record["duration_ms"],
            "files": record["outputs"],
        }
