"""The command line as a user types it (subprocess, real stdout/stderr)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image


def cli(*args, store, check=True):
    env = os.environ | {"OVGRASP_SESSIONS": str(store), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, "-m", "ovgrasp_studio.cli", *args], env=env,
                          capture_output=True, text=True, timeout=300)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return tmp_path_factory.mktemp("sessions")


def test_objects_list_json_has_ten_procedural_categories_and_packaged_meshes(store):
    objects = json.loads(cli("objects", "list", "--json", store=store).stdout)["objects"]
    procedural = {o["category"]: set(o["parts"]) for o in objects if o["source"] == "procedural"}
    assert procedural["mug"] == {"handle", "body", "rim"}
    assert {"bottle", "bowl", "box", "mug", "hammer", "scissors", "tshape", "pan", "spatula", "knife"} <= set(procedural)
    for category in procedural:
        names = [o["name"] for o in objects if o["category"] == category and o["source"] == "procedural"]
        assert len(names) >= 50
    assert any(o["split"] == "packaged" for o in objects)


def test_observe_json_creates_a_complete_session(store):
    out = json.loads(cli("observe", "--object", "mug/003", "--seed", "0", "--json", store=store).stdout)
    folder = store / out["session"]
    assert out["path"] == str(folder)
    manifest = json.loads((folder / "session.json").read_text())
    assert manifest["schema_version"] == 1 and manifest["status"] == "complete"
    assert manifest["stages"]["observe"]["status"] == "complete"
    stage = folder / "stages" / "observe"
    rgb = np.asarray(Image.open(stage / "rgb.png"))
    depth = np.load(stage / "depth.npy", allow_pickle=False)
    assert rgb.shape == (480, 640, 3) and depth.shape == (480, 640) and rgb.std() > 10
    scene_ids = np.load(stage / "scene_object_id.npy", allow_pickle=False)
    assert (scene_ids == -2).sum() > 1000 and (scene_ids == 0).any()     # the observed cloud holds the table
    chosen = folder / "stages" / "segment_scene"                          # the method cut the instance out
    assert json.loads((chosen / "segmentation.json").read_text())
    points = np.load(chosen / "points.npy", allow_pickle=False)
    part_id = np.load(chosen / "part_id.npy", allow_pickle=False)
    assert points.shape == (4096, 3) and np.isfinite(points).all()
    assert {0, 1, 2} <= set(np.unique(part_id).tolist())   # handle, body and rim all seen
    assert (part_id == -1).mean() < 0.05                   # the segmentation's stray table points are few
    assert out["parts"]["handle"] > 50
    listed = json.loads(cli("sessions", "list", "--json", store=store).stdout)["sessions"]
    assert out["session"] in {s["id"] for s in listed}


def test_same_seed_gives_the_same_cloud(store):
    a = json.loads(cli("observe", "--object", "box/001", "--seed", "3", "--json", store=store).stdout)
    b = json.loads(cli("observe", "--object", "box/001", "--seed", "3", "--json", store=store).stdout)
    pa = np.load(store / a["session"] / "stages/segment_scene/points.npy")
    pb = np.load(store / b["session"] / "stages/segment_scene/points.npy")
    np.testing.assert_array_equal(pa, pb)


def test_unknown_object_is_a_clear_error_and_creates_no_session(store):
    before = set(os.listdir(store))
    proc = cli("observe", "--object", "mug/999", store=store, check=False)
    assert proc.returncode == 2
    assert "error: no object named 'mug/999'" in proc.stderr and "hint:" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert set(os.listdir(store)) == before


def test_objects_show_writes_a_png(store, tmp_path):
    out = tmp_path / "mug.png"
    info = json.loads(cli("objects", "show", "mug/003", "-o", str(out), "--json", store=store).stdout)
    assert info["parts"] == ["handle", "body", "rim"]
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape[0] > 100 and len(np.unique(image.reshape(-1, 3), axis=0)) > 10


def test_a_scene_spec_file_is_the_same_scene_as_repeated_objects_and_bad_specs_say_what_to_write(store, tmp_path):
    spec = tmp_path / "scene.json"
    spec.write_text(json.dumps({"objects": ["mug/003", "bowl/041"]}))
    out = json.loads(cli("observe", "--scene", str(spec), "--json", store=store).stdout)
    manifest = json.loads((store / out["session"] / "session.json").read_text())
    assert manifest["inputs"]["objects"] == ["mug/003", "bowl/041"]
    for text, says in ((json.dumps({"objects": ["mug/003"], "poses": []}), "one key 'objects'"),
                       ("[1, 2", "not JSON"), (json.dumps({"objects": []}), "list of 1-4"),
                       (json.dumps({"objects": ["kettel/003"]}), "kettel")):
        spec.write_text(text)
        bad = cli("observe", "--scene", str(spec), store=store, check=False)
        assert bad.returncode == 2 and says in bad.stderr and "Traceback" not in bad.stderr, bad.stderr
    both = cli("observe", "--scene", str(spec), "--object", "mug/003", store=store, check=False)
    assert both.returncode == 2 and "exactly one" in both.stderr
