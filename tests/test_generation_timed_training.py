"""scripts/gpu_train_generator.sh on the CPU: two steps from the shipped weights, outputs complete."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from ovgrasp_studio.atomic import save_npz, write_json
from ovgrasp_studio.datagen.config import DATASET_VERSION
from ovgrasp_studio.datagen.views import ViewCache, view_seed
from ovgrasp_studio.generation.checkpoint import default_checkpoint, load_generator, read_checkpoint_info
from ovgrasp_studio.generation.timed_training import pick_device, planned_steps, steps_so_far

ROOT = Path(__file__).resolve().parents[1]
INSTANCES = ("box/000", "mug/000")


def tiny_dataset(tmp_path: Path) -> tuple[Path, Path]:
    """Two real labelled instances and synthetic cached views of them (no rendering)."""
    data, cache = tmp_path / "grasps", tmp_path / "cache"
    entries = []
    for name in INSTANCES:
        for suffix in (".npz", ".json"):
            dst = data / "train" / f"{name}{suffix}"
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(ROOT / "data" / "grasps" / "train" / f"{name}{suffix}", dst)
        entries.append({"name": name, "split": "train"})
        mesh_hash = json.loads((data / "train" / f"{name}.json").read_text())["mesh_hash"]
        views = ViewCache(cache / "views" / DATASET_VERSION)
        rng = np.random.default_rng(len(entries))
        for v in range(4):
            cloud = (rng.normal(size=(4096, 3)) * [0.03, 0.03, 0.04] + [0, 0, 0.05]).astype(np.float32)
            save_npz(views.path(name, view_seed(name, v, 0)), cloud=cloud, object_pose=np.eye(4),
                     cloud_transform=np.eye(4), mesh_hash=np.array(mesh_hash))
    write_json(data / "manifest.json", {"dataset_version": DATASET_VERSION, "instances": entries})
    return data, cache


def test_planned_steps_fit_the_time_left():
    assert planned_steps(100.0, 1.0, max_steps=None) == 90
    assert planned_steps(100.0, 1.0, max_steps=7) == 7
    assert planned_steps(0.5, 1.0, max_steps=None) == 1       # always at least one step
    assert pick_device("cpu") == "cpu" and pick_device("auto") in ("cpu", "cuda")


def test_a_slow_run_stops_at_the_deadline_and_keeps_its_weights(tmp_path, monkeypatch):
    from ovgrasp_studio.generation import timed_training
    from ovgrasp_studio.generation.checkpoint import save_checkpoint
    from ovgrasp_studio.generation.dataset import InMemoryGraspDataset
    from ovgrasp_studio.generation.model import GraspDiffusionModel, tiny_generator_config

    from test_generation_train import samples

    init = save_checkpoint(tmp_path / "tiny", GraspDiffusionModel(tiny_generator_config()), data_version="test",
                           training={"steps": 5})
    monkeypatch.setattr(timed_training, "planned_steps", lambda *a, **k: 100_000)   # far more than fit
    record = timed_training.continue_training(InMemoryGraspDataset(samples()), tmp_path / "out", data_version="test",
                                              init=init, minutes=0.01, device="cpu", pilot_steps=1, batch_size=2,
                                              grasps_per_cloud=2, record={"note": "kept"})
    assert 1 <= record["steps"] < 100_000 and "stopped" in record and record["note"] == "kept"
    assert record["total_steps"] == 5 + record["steps"]
    saved = json.loads((tmp_path / "out" / "generator_training.json").read_text())
    assert saved["steps"] == record["steps"] and (tmp_path / "out" / "generator.safetensors").exists()


@pytest.mark.skipif(not (ROOT / "data" / "grasps" / "train" / "box" / "000.npz").exists(), reason="no grasp labels")
def test_the_gpu_script_continues_the_shipped_generator_on_the_cpu(tmp_path):
    data, cache = tiny_dataset(tmp_path)
    out = tmp_path / "out"
    env = dict(os.environ, OUT=str(out), MINUTES="2", MAX_STEPS="2", DEVICE="cpu", OVGRASP_CACHE=str(cache),
               PY=sys.executable, OMP_NUM_THREADS="1")
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "gpu_train_generator.sh"), "--data", str(data),
                           "--batch-size", "2", "--grasps-per-cloud", "4", "--pilot-steps", "1", "--seed", "2"],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    record = json.loads((out / "generator_training.json").read_text())
    shipped = read_checkpoint_info(default_checkpoint("generator"), "generator")
    assert record["steps"] == 2 and record["device"] == "cpu" and "partial" not in record
    assert record["continued"]["sha256"] == shipped.weights_sha256
    assert record["total_steps"] == steps_so_far(shipped.training) + 2 == 7502   # the shipped run: 7500
    assert len(json.loads((out / "generator_loss.json").read_text())["loss"]) == 2
    assert (out / "generator_loss.png").stat().st_size > 0
    trained, before = load_generator(out / "generator.safetensors"), load_generator()
    changed = [k for k, v in trained.state_dict().items() if not torch.equal(v, before.state_dict()[k])]
    assert changed   # two AdamW steps moved the weights
