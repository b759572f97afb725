"""A tiny real datagen run: files, resumability, verified negatives, the reader's frames."""

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ovgrasp_studio import gripper
from ovgrasp_studio.datagen import (
    DATASET_VERSION,
    DatagenConfig,
    PerturbConfig,
    finished_instances,
    generate_dataset,
    read_instance,
    read_manifest,
)
from ovgrasp_studio.datagen.dataset import instance_stem
from ovgrasp_studio.datagen.views import ViewCache, render_view
from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.objects.library import load_object
from ovgrasp_studio.simulation import run_trial

TINY = DatagenConfig(perturb=PerturbConfig(per_positive=2))
RUN = dict(categories=["box"], train_instances=1, test_instances=0, grasps_per_instance=4, workers=1,
           progress=False, config=TINY)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("grasps")
    summary = generate_dataset(root, **RUN)
    return root, summary


def test_tiny_run_writes_a_readable_instance_with_positives_and_negatives(tiny):
    root, summary = tiny
    assert summary.generated == ["train:box/000"] and not summary.failed and not summary.short
    g = read_instance(root, "train", "box/000")
    assert g.record["dataset_version"] == DATASET_VERSION and g.record["counts"]["antipodal_positives"] == 4
    assert g.poses.dtype == np.float32 and g.poses.shape == (len(g), 4, 4)
    antipodal = g.kind == 0
    assert g.label[antipodal].sum() == 4 and (g.source[antipodal] == -1).all()
    perturbed = ~antipodal
    assert perturbed.sum() >= 1 and (g.label[g.source[perturbed]] == 1).all()    # perturbations of positives
    assert np.isfinite(g.contacts[antipodal]).all() and np.isnan(g.contacts[perturbed]).all()
    assert g.n_positive + g.n_negative == len(g) and g.n_negative >= 1
    # a held grasp names the parts both fingers touched
    assert (g.finger_parts[g.label == 1] >= 0).all()
    assert set(g.reason_names()) <= {"success", "collision_at_start", "no_contact", "slipped_during_lift", "dropped_in_shake"}
    manifest = read_manifest(root)
    assert manifest["totals"]["train"]["box"]["positives"] == g.n_positive
    assert manifest["instances"][0]["file"] == "train/box/000.npz"


def test_stored_labels_replay_in_mujoco(tiny):
    """Every stored outcome is the trial's verdict: re-simulating with the stored seed agrees."""
    root, _ = tiny
    g = read_instance(root, "train", "box/000")
    obj = load_object("box/000")
    pick = list(np.flatnonzero(g.label == 0)[:3]) + list(np.flatnonzero(g.label == 1)[:2])
    for i in pick:
        outcome = run_trial(obj, g.poses[i], seed=int(g.trial_seed[i]), params=TINY.trial)
        assert outcome.success == bool(g.label[i]) and outcome.reason == g.reason_names()[i]


def test_second_run_skips_finished_instances(tiny):
    root, _ = tiny
    stem = instance_stem(root, "train", "box/000")
    before = stem.with_suffix(".npz").stat().st_mtime_ns
    again = generate_dataset(root, **RUN)
    assert again.skipped == ["train:box/000"] and again.generated == []
    assert stem.with_suffix(".npz").stat().st_mtime_ns == before


def test_changed_config_is_refused_not_mixed(tiny):
    root, _ = tiny
    with pytest.raises(InvalidInputError, match="another datagen config"):
        generate_dataset(root, **{**RUN, "grasps_per_instance": 5})


def test_half_written_instance_is_redone(tmp_path):
    """An npz without its JSON (a run killed between the two writes) counts as unfinished."""
    cfg = DatagenConfig(perturb=PerturbConfig(per_positive=0))
    run = {**RUN, "grasps_per_instance": 1, "config": cfg}
    generate_dataset(tmp_path, **run)
    stem = instance_stem(tmp_path, "train", "box/000")
    stem.with_suffix(".json").unlink()
    assert finished_instances(tmp_path) == []
    redo = generate_dataset(tmp_path, **run)
    assert redo.generated == ["train:box/000"]
    assert not list(tmp_path.rglob(".*.tmp-*"))        # atomic writes leave no temp files behind


def test_bad_requests_say_what_to_do(tmp_path):
    with pytest.raises(InvalidInputError, match="unknown"):
        generate_dataset(tmp_path, categories=["boxes"], progress=False)
    with pytest.raises(InvalidInputError, match="only 20 train"):
        generate_dataset(tmp_path, categories=["box"], train_instances=21, progress=False)
    with pytest.raises(InvalidInputError, match="nothing to generate"):
        generate_dataset(tmp_path, categories=["box"], train_instances=0, test_instances=0, progress=False)
    with pytest.raises(InvalidInputError):
        generate_dataset(tmp_path, categories=["box"], grasps_per_instance=0, progress=False)
    with pytest.raises(NotFoundError, match="datagen"):
        read_manifest(tmp_path)


def test_render_view_moves_grasps_with_the_object(tiny, tmp_path):
    root, _ = tiny
    g = read_instance(root, "train", "box/000")
    view = render_view(g, seed=3)
    assert view.cloud.shape == (4096, 3) and view.cloud.dtype == np.float32
    assert view.grasps.shape == g.poses.shape and np.array_equal(view.labels, g.label)
    expected = view.cloud_transform @ view.object_pose @ g.poses[0].astype(np.float64)
    assert np.allclose(view.grasps[0], expected, atol=1e-5)
    assert view.cloud[:, 2].min() > -0.003                  # the object stands on the table
    cache = ViewCache(tmp_path / "views")
    first = cache.view(g, 3)
    assert np.array_equal(first.cloud, view.cloud)          # deterministic re-render
    assert cache.path("box/000", 3).exists()
    assert np.array_equal(cache.view(g, 3).cloud, view.cloud)


@pytest.mark.slow
def test_reader_yields_generation_samples_in_consistent_frames(tiny, tmp_path):
    from ovgrasp_studio.datagen.reader import GraspViewDataset
    from ovgrasp_studio.generation.dataset import GraspDataset, GraspSample, check_sample

    root, _ = tiny
    cache = ViewCache(tmp_path / "views")
    ds = GraspViewDataset(root, "train", views_per_instance=1, cache=cache)
    g = read_instance(root, "train", "box/000")
    assert isinstance(ds, GraspDataset) and len(ds) == len(g)
    assert np.array_equal(ds.labels, g.label.astype(np.float32))
    tree_dist = []
    for i in range(len(ds)):
        s = ds[i]
        assert isinstance(s, GraspSample) and s.cloud.shape == (4096, 3)
        check_sample(s, i)
        assert s.label == ds.labels[i]
        if s.label == 1:
            tcp = gripper.tcp_positions(s.grasp[None])[0]
            tree_dist.append(cKDTree(s.cloud).query(tcp)[0])
    # a held grasp closes on the object: its TCP sits within the box's half-width of the visible surface
    assert len(tree_dist) >= 4 and max(tree_dist) < 0.04 and np.median(tree_dist) < 0.02
    # augmentation is a rigid move of cloud and grasp together: the un-augmented sample agrees
    plain = GraspViewDataset(root, "train", views_per_instance=1, cache=cache, augment=None, positives_only=True)
    assert len(plain) == g.n_positive and (plain.labels == 1).all()
    s = plain[0]
    assert np.allclose(s.grasp, plain.view(0, 0).grasps[plain.locate(0)[2]])
    assert json.loads((root / "manifest.json").read_text())["dataset_version"] == DATASET_VERSION


@pytest.mark.slow
def test_per_view_samples_hold_every_grasp_and_epochs_redraw_the_augmentation(tiny, tmp_path):
    from ovgrasp_studio.datagen.reader import GraspViewDataset

    root, _ = tiny
    cache = ViewCache(tmp_path / "views")
    g = read_instance(root, "train", "box/000")
    ds = GraspViewDataset(root, "train", views_per_instance=2, cache=cache, per_view=True, positives_only=True)
    assert len(ds) == 2 and (ds.labels == 1).all()
    s = ds[1]
    assert s.grasp.shape == (g.n_positive, 4, 4) and (s.label == 1).all()
    plain = GraspViewDataset(root, "train", views_per_instance=2, cache=cache, per_view=True, augment=None)
    view = plain.view(0, 1)
    assert np.allclose(plain[1].grasp, view.grasps, atol=1e-6) and np.array_equal(plain[1].label, view.labels)
    # all grasps of a view move with its cloud by one rigid transform
    T = s.grasp[0] @ np.linalg.inv(view.grasps[g.label == 1][0])
    assert np.allclose(T @ view.grasps[g.label == 1], s.grasp, atol=1e-4)
    before = ds[1].cloud.copy()
    ds.set_epoch(1)
    assert not np.allclose(ds[1].cloud, before)
    ds.set_epoch(0)
    assert np.array_equal(ds[1].cloud, before)


def test_reader_refuses_a_missing_split(tiny):
    from ovgrasp_studio.datagen.reader import GraspViewDataset

    root, _ = tiny
    with pytest.raises(NotFoundError):
        GraspViewDataset(root, "test")
    with pytest.raises(InvalidInputError):
        GraspViewDataset(root, "validation")


@pytest.mark.slow
def test_pool_run_matches_serial_run(tmp_path):
    """One instance per pool task, trials sequential in the worker: same labels as one process."""
    run = {**RUN, "categories": ["box", "tshape"], "grasps_per_instance": 2,
           "config": DatagenConfig(perturb=PerturbConfig(per_positive=1))}
    serial = generate_dataset(tmp_path / "serial", **run)
    pooled = generate_dataset(tmp_path / "pooled", **{**run, "workers": 2})
    assert sorted(serial.generated) == sorted(pooled.generated) == ["train:box/000", "train:tshape/000"]
    assert pooled.workers == 2
    for name in ("box/000", "tshape/000"):
        a, b = read_instance(tmp_path / "serial", "train", name), read_instance(tmp_path / "pooled", "train", name)
        assert np.array_equal(a.poses, b.poses) and np.array_equal(a.label, b.label)
        assert np.array_equal(a.reason, b.reason) and np.array_equal(a.trial_seed, b.trial_seed)


def test_card_tables_count_what_is_on_disk(tiny, tmp_path):
    from ovgrasp_studio.datagen.card import card_tables
    from ovgrasp_studio.datagen.views import prerender

    root, _ = tiny
    g = read_instance(root, "train", "box/000")
    text = card_tables(root)
    assert f"| train | box | 1 | {g.n_positive} |" in text and "| box | antipodal |" in text
    cache = ViewCache(tmp_path / "views")
    tasks = [("box/000", 11, g.record["mesh_hash"])]
    assert prerender(tasks, cache, workers=1, progress=False) == 1
    assert prerender(tasks, cache, workers=1, progress=False) == 0      # cached: nothing to render
    with pytest.raises(InvalidInputError, match="another version of its mesh"):
        ViewCache(tmp_path / "other").cloud("box/000", 11, "0" * 64)


def test_part_balanced_weights_even_out_the_parts_under_the_fingers():
    from ovgrasp_studio.datagen.reader import part_balanced_weights

    # 8 grasps on part 0, 2 on part 1 (one of them also touches part 0), 1 on no part
    parts = np.array([[0, 0]] * 7 + [[0, 1], [1, 1], [-1, 0]])
    assert np.allclose(part_balanced_weights(parts, 0.0), 1.0)
    w = part_balanced_weights(parts, 1.0)
    share = {p: w[(parts == p).any(1)].sum() / w.sum() for p in (-1, 0, 1)}
    assert abs(share[1] - share[-1]) < 1e-9 and share[1] > 0.3          # rare parts drawn as often as each other
    assert np.isclose(w.mean(), 1.0) and (w > 0).all()
    half = part_balanced_weights(parts, 0.5)
    assert w[8] > half[8] > 1 > half[0] > w[0]                           # the exponent interpolates


def test_part_balance_is_refused_where_it_has_no_meaning(tiny):
    from ovgrasp_studio.datagen.reader import GraspViewDataset

    root, _ = tiny
    with pytest.raises(InvalidInputError, match="outside"):
        GraspViewDataset(root, "train", per_view=True, part_balance=2.0)
    with pytest.raises(InvalidInputError, match="per_view"):
        GraspViewDataset(root, "train", part_balance=0.5)



def test_a_dataset_written_with_fewer_failure_reasons_still_reads_by_name(tiny, tmp_path):
    """The taxonomy grows (a new trial protocol adds reasons): stored codes are remapped by name."""
    import shutil

    from ovgrasp_studio.atomic import load_npz, save_npz
    from ovgrasp_studio.simulation.outcome import REASONS

    root = tmp_path / "grasps"
    shutil.copytree(tiny[0], root)
    before = read_instance(root, "train", "box/000").reason_names()
    stem = instance_stem(root, "train", "box/000")
    arrays = load_npz(stem.with_suffix(".npz"))
    older = ("no_contact", "success", "collision_at_start", "slipped_during_lift", "dropped_in_shake")
    arrays["reason_names"] = np.array(older)
    arrays["reason"] = np.array([older.index(r) for r in before], np.int8)
    save_npz(stem.with_suffix(".npz"), **arrays)
    assert read_instance(root, "train", "box/000").reason_names() == before
    arrays["reason_names"] = np.array(("success", "teleported"))
    save_npz(stem.with_suffix(".npz"), **arrays)
    with pytest.raises(InvalidInputError, match="other reason or kind codes"):
        read_instance(root, "train", "box/000")
    assert set(before) <= set(REASONS)


def _starts_a_child(x: int) -> tuple[int, bool]:
    import multiprocessing as mp

    child = mp.get_context("spawn").Process(target=abs, args=(x,))
    child.start()
    child.join()
    return x, child.exitcode == 0


def test_datagen_workers_may_start_a_child_process():
    """An instance's first trial starts CoACD's crash-guard child (objects/collision.py): datagen's
    workers must not be daemonic, or every instance without a cached hull fails."""
    from ovgrasp_studio.datagen.generate import map_unordered

    assert sorted(map_unordered(_starts_a_child, [1, 2, 3], workers=2)) == [(1, True), (2, True), (3, True)]
