"""#16 item 3: the scene is segmented by the method (plane, clusters, chosen instance)."""

from __future__ import annotations

import numpy as np
import pytest
from support.synthetic import build_session

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.depth_noise import SENSOR
from ovgrasp_studio.perception.observe import observe
from ovgrasp_studio.perception.scene import TABLE_ID, TABLE_TOP_Z
from ovgrasp_studio.perception.segment_scene import PLANE_LABEL, evaluate, segment_scene
from ovgrasp_studio.pipeline.files import StageFiles
from ovgrasp_studio.pipeline.source import Source
from ovgrasp_studio.session import SessionStore


@pytest.fixture(scope="module")
def scene_one():
    return observe(["mug/020"], seed=1, n_points=None, depth_noise=SENSOR, scene_cloud=True)


@pytest.fixture(scope="module")
def scene_three():
    return observe(["mug/021", "bowl/025", "box/027"], seed=3, n_points=None, depth_noise=SENSOR, scene_cloud=True)


def test_the_observed_scene_cloud_holds_the_table_with_its_labels(scene_one):
    ids = scene_one.cloud.object_id
    assert (ids == TABLE_ID).mean() > 0.5 and (ids == 0).sum() > 5000
    dist = np.linalg.norm(scene_one.cloud.points - scene_one.camera.pose[:3, 3], axis=1)
    assert dist.max() <= 1.5 + 1e-4                     # the working volume


def test_plane_and_instance_are_recovered_under_sensor_noise(scene_one):
    seg = segment_scene(scene_one.cloud.points, camera_pose=scene_one.camera.pose, seed=1)
    assert abs(seg.table_z - TABLE_TOP_Z) * 1e3 < 2.0                       # mm
    assert np.degrees(np.arccos(min(1.0, seg.plane[2]))) < 0.5            # normal up, towards the camera
    truth = evaluate(seg, scene_one.cloud.object_id)
    assert truth["object_index"] == 0 and truth["instance_iou"] >= 0.95
    table = scene_one.cloud.object_id == TABLE_ID
    assert (seg.labels[table] == PLANE_LABEL).mean() > 0.99               # the table is removed


def test_three_objects_are_three_clusters_and_a_relation_picks_one(scene_three):
    cloud, camera = scene_three.cloud, scene_three.camera
    seg = segment_scene(cloud.points, camera_pose=camera.pose, seed=3)
    assert len(seg.clusters) >= 3
    for k in range(3):                                   # every object is mostly one cluster
        mine = cloud.object_id == k
        best = max(((seg.labels == c) & mine).sum() / ((seg.labels == c) | mine).sum() for c in range(len(seg.clusters)))
        assert best >= 0.8, (k, best)
    # the ground-truth leftmost object in the camera's x
    cam_x = [((cloud.points[cloud.object_id == k].mean(0) - camera.pose[:3, 3]) @ camera.pose[:3, :3])[0]
             for k in range(3)]
    for relation, expected in (("left", int(np.argmin(cam_x))), ("right", int(np.argmax(cam_x)))):
        seg = segment_scene(cloud.points, camera_pose=camera.pose, relation=relation, seed=3)
        assert evaluate(seg, cloud.object_id)["object_index"] == expected, relation
    seg = segment_scene(cloud.points, camera_pose=camera.pose, seed=3)
    assert seg.rule.startswith("default") and seg.chosen is not None
    assert not seg.warnings or "names no relation" in seg.warnings[0]


def test_the_instruction_names_its_object_among_three(scene_three):
    """grounding/naming.py with the shipped offline scorer: each object of the scene is picked by
    its category word, and the record keeps every cluster's name score."""
    from ovgrasp_studio.grounding.naming import name_scores
    from ovgrasp_studio.grounding.scorer import make_scorer

    scorer = make_scorer("offline")
    cloud, camera = scene_three.cloud, scene_three.camera
    for k, word in enumerate(("mug", "bowl", "box")):
        seg = segment_scene(cloud.points, camera_pose=camera.pose, seed=3, colors=cloud.colors,
                            namer=lambda clusters, w=word: name_scores(scorer, w, clusters))
        assert evaluate(seg, cloud.object_id)["object_index"] == k, (word, seg.rule)
        assert seg.rule.startswith("by name") and all("name_score" in c for c in seg.clusters)


def test_a_relation_chooses_among_the_named_clusters_only():
    from ovgrasp_studio.perception.segment_scene import pick

    clusters = [{"centroid": [x, 0.0, 0.0], "points": n} for x, n in ((-0.3, 500), (0.0, 900), (0.3, 400))]
    # the leftmost cluster is not the named object: "the mug on the left" is the left of the two mugs
    i, rule, _ = pick(clusters, "left", names=np.array([0.1, 0.8, 0.78]))
    assert i == 1 and rule.startswith("by name: 2 of 3") and "relation left" in rule
    assert pick(clusters, "left", names=np.array([0.75, 0.8, 0.78]))[0] == 0      # all three within the margin
    assert pick(clusters, "smallest", names=np.array([0.1, 0.8, 0.78]))[0] == 2
    assert pick(clusters, None, names=np.array([0.9, 0.1, 0.2]))[0] == 0       # by name alone
    assert pick(clusters, "smallest")[0] == 2 and pick(clusters, "largest")[0] == 1


def test_a_cloud_without_a_table_or_with_nothing_on_it_is_said_so(scene_one):
    obj = scene_one.cloud.points[scene_one.cloud.object_id == 0]
    with pytest.raises(InvalidInputError, match="no support plane"):
        segment_scene(obj, seed=0)
    whole = segment_scene(obj, seed=0, require_plane=False)
    assert whole.table_z is None and whole.chosen == 0 and "whole cloud" in whole.warnings[0]
    table = scene_one.cloud.points[scene_one.cloud.object_id == TABLE_ID]
    empty = segment_scene(table, camera_pose=scene_one.camera.pose, seed=0)
    assert empty.chosen is None and "holds nothing" in " ".join(empty.warnings)


def test_a_sensor_scan_with_a_table_is_segmented_by_run_points(tmp_path, scene_three):
    from ovgrasp_studio.perception.cloud import PointCloud
    from ovgrasp_studio.perception.io import write_ply

    ply = tmp_path / "scan.ply"
    write_ply(ply, PointCloud(points=scene_three.cloud.points, colors=scene_three.cloud.colors))   # no labels
    sid = build_session(tmp_path / "store", source=Source.points(ply), stop_after="views")
    with SessionStore(tmp_path / "store").open(sid) as s:
        files = StageFiles(s)
        record = files.segmentation()
        assert record["plane"] is not None and abs(files.table_z() - TABLE_TOP_Z) < 0.003
        assert len(record["clusters"]) >= 3 and files.cloud().object_id is None
        assert len(files.cloud()) == 1024 and s.stage_status("views") == "complete"


def test_a_three_object_session_judges_the_object_it_picked(tmp_path):
    source = Source.library(["mug/021", "bowl/025", "box/027"])
    sid = build_session(tmp_path, source=source, variant=False)
    with SessionStore(tmp_path).open(sid) as s:
        files = StageFiles(s)
        assert s.stage_status("segment_scene") == "complete"
        record = files.segmentation()
        assert abs(record["table_z"]) < 0.005 and len(record["clusters"]) >= 3
        k = files.judged_object()
        truth = files.cloud().object_id
        assert (truth == k).mean() > 0.95               # the instance is one object
        verdict = files.verdict()
        inst = verdict["instance"]
        assert inst["picked_object"] == source.object_names[k] and inst["instance_iou"] > 0.8
        assert inst["meant_object"] == "mug/021"          # the instruction asks for the mug
        assert inst["wrong_object"] == (k != 0)
        assert (inst["note"] is not None) == inst["wrong_object"]
        assert files.part_names() == list(source.object_models()[k].part_names)


def test_the_new_stage_survives_a_resume_and_is_in_the_recording(tmp_path):
    from ovgrasp_studio.pipeline.graph import RunContext, run_stages
    from ovgrasp_studio.pipeline.models import ModelRegistry
    from ovgrasp_studio.pipeline.params import PipelineParams
    from ovgrasp_studio.recording import write_recording
    from support.synthetic import PARAMS, SYNTHETIC_STAGES

    from test_recording import entity_paths, read

    sid = build_session(tmp_path, stop_after="segment_scene")
    with SessionStore(tmp_path).open(sid, write=True) as s:
        assert s.stage_status("segment_scene") == "complete" and s.stage_status("views") is None
        before = s.load_array("segment_scene", "points").copy()
        ctx = RunContext(session=s, params=PARAMS, inputs=s.manifest["inputs"], models=ModelRegistry(),
                         source=Source.from_inputs(s.manifest["inputs"]), progress=False)
        done = run_stages(ctx, SYNTHETIC_STAGES, has_ground_truth=True)
        assert done["observe"] == "cached" and done["segment_scene"] == "cached" and done["views"] == "ran"
        np.testing.assert_array_equal(before, s.load_array("segment_scene", "points"))
        assert s.load_array("contacts", "contact_dist").shape[1] == len(before)
        s.finish("complete")
    assert isinstance(PARAMS, PipelineParams)
    rec = read(write_recording(sid, store_root=tmp_path))
    paths = entity_paths(rec)
    assert {"/world/segmentation/plane", "/world/segmentation/clusters", "/world/segmentation/chosen",
            "/info/segmentation", "/world/table"} <= paths


def test_observe_cli_gives_a_segmented_multi_object_session(tmp_path, capsys):
    import json

    from ovgrasp_studio.cli import main

    main(["observe", "--object", "mug/003", "--object", "bowl/041", "--seed", "0", "--json", "--store", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert out["objects"] == ["mug/003", "bowl/041"] and out["segmentation"]["clusters"] >= 2
    assert abs(out["segmentation"]["table_z"]) < 0.005
    with SessionStore(tmp_path).open(out["session"]) as s:
        files = StageFiles(s)
        assert (files.scene_cloud().object_id == TABLE_ID).any()          # the cloud contains the table
        assert s.stage_status("segment_scene") == "complete" and files.scene_labels() is not None


def test_a_scene_naming_an_unknown_or_too_many_objects_is_refused():
    with pytest.raises(Exception, match="mug/999|no object"):
        Source.library(["mug/003", "mug/999"])
    with pytest.raises(InvalidInputError, match="1 to 4"):
        Source.library(["mug/001", "mug/002", "mug/003", "mug/004", "mug/005"])
    assert Source.library(["mug/003"]).inputs == Source.library("mug/003").inputs


def test_an_instance_at_the_image_border_is_said_so(scene_one):
    from ovgrasp_studio.pipeline.segment_scene import touches_border

    camera = scene_one.camera.to_dict()
    obj = scene_one.cloud.points[scene_one.cloud.object_id == 0]
    assert touches_border(obj, camera) == 0                      # framed: inside the image
    uv, _ = scene_one.camera.project(scene_one.cloud.points)
    edge = scene_one.cloud.points[uv[:, 0] < 1.5]                # the table's points at the left border
    assert touches_border(edge, camera) == len(edge) > 0
    assert touches_border(obj, None) == 0


def test_a_scene_without_a_table_fails_its_stage_with_the_record_kept(tmp_path, scene_one):
    from ovgrasp_studio.perception.cloud import PointCloud
    from ovgrasp_studio.pipeline.segment_scene import segment_into

    store = SessionStore(tmp_path)
    with store.create("observation", {"object": "mug/020", "seed": 1}, {}, label="no-table") as s:
        files = StageFiles(s)
        obj = scene_one.cloud.object_id == 0
        files.write_scene_cloud(PointCloud(points=scene_one.cloud.points[obj], colors=scene_one.cloud.colors[obj]))
        with pytest.raises(InvalidInputError, match="no support plane"):
            segment_into(files, seed=0, n_points=512, camera_pose=scene_one.camera.pose)
        record = files.segmentation()
        assert record["chosen"] is None and "no support plane" in record["warnings"][0]
