"""Training loops: seeded, cosine-scheduled AdamW, clear errors for unusable datasets."""

import numpy as np
import pytest
import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation.dataset import GraspSample, InMemoryGraspDataset
from ovgrasp_studio.generation.frames import NormalisedFrame
from ovgrasp_studio.generation.model import tiny_generator_config
from ovgrasp_studio.generation.train import TrainConfig, _yaw, generator_batch, train_generator
from ovgrasp_studio.gripper import TCP_Z, pose_from_tcp


def samples(n=6, label=1.0, points=200):
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        cloud = (rng.normal(size=(points + i, 3)) * 0.03 + [0.4, 0.1 * i, 0.05]).astype(np.float32)
        grasp = pose_from_tcp(cloud.mean(0) + [0, 0, 0.03], np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
        out.append(GraspSample(cloud, grasp, label))
    return out


def test_training_is_seeded_and_follows_a_cosine_schedule():
    data = InMemoryGraspDataset(samples())
    cfg = TrainConfig(batch_size=2, grasps_per_cloud=2)
    a = train_generator(data, tiny_generator_config(), cfg, steps=6, progress=False)
    b = train_generator(data, tiny_generator_config(), cfg, steps=6, progress=False)
    assert np.array_equal(a.history["loss"], b.history["loss"])
    assert set(a.history) == {"loss", "loss_t", "loss_r", "lr"} and a.history["loss"].shape == (6,)
    lr = a.history["lr"]
    assert lr[0] == pytest.approx(1e-4) and np.all(np.diff(lr) < 0) and lr[-1] < 0.1e-4
    c = train_generator(data, tiny_generator_config(), TrainConfig(batch_size=2, grasps_per_cloud=2, seed=1), steps=6,
                        progress=False)
    assert not np.array_equal(a.history["loss"], c.history["loss"])


def test_epochs_count_positive_samples_only():
    data = InMemoryGraspDataset(samples(4) + samples(4, label=0.0))
    result = train_generator(data, tiny_generator_config(), TrainConfig(batch_size=2), epochs=1.5, progress=False)
    assert result.steps == 3     # 1.5 epochs x 4 positives / batch 2


def test_unusable_requests_are_refused():
    data = InMemoryGraspDataset(samples(2, label=0.0))
    with pytest.raises(InvalidInputError, match="no positive"):
        train_generator(data, tiny_generator_config(), steps=1, progress=False)
    good = InMemoryGraspDataset(samples(2))
    with pytest.raises(InvalidInputError, match="exactly one"):
        train_generator(good, tiny_generator_config(), steps=1, epochs=1, progress=False)
    with pytest.raises(InvalidInputError, match="sample 0"):
        InMemoryGraspDataset([GraspSample(np.zeros((5, 2), np.float32), np.eye(4, dtype=np.float32))])

    class Lazy:   # a storage-backed dataset is checked batch by batch
        labels = np.ones(1)
        def __len__(self):
            return 1
        def __getitem__(self, i):
            return GraspSample(np.zeros((5, 2), np.float32), np.eye(4, dtype=np.float32))
    with pytest.raises(InvalidInputError, match="sample 0"):
        train_generator(Lazy(), tiny_generator_config(), steps=1, progress=False)


def test_batches_put_cloud_and_grasp_in_the_same_frame():
    s = samples(1)[0]
    cfg = tiny_generator_config()
    clouds, poses = generator_batch([s], cfg, np.random.default_rng(0), augment_yaw=False)
    assert clouds.shape == (1, cfg.num_points, 3) and poses.shape == (1, 1, 4, 4)
    centre = s.cloud.mean(0)
    frame = NormalisedFrame.from_cloud(s.cloud, cfg.scale_m, cfg.canonical_yaw)
    tcp = s.grasp[:3, 3] + TCP_Z * s.grasp[:3, 2]
    q = frame.rotation
    assert np.allclose(poses[0, 0, :3, 3].numpy(), q.T @ (tcp - centre) / cfg.scale_m, atol=1e-5)
    assert np.allclose(poses[0, 0, :3, :3].numpy(), q.T @ s.grasp[:3, :3], atol=1e-6)
    # Yaw augmentation turns cloud and grasp together about the vertical through the centroid.
    cloud, grasp = _yaw(s.cloud, s.grasp[None], np.pi / 2)
    grasp = grasp[0]
    assert np.allclose(cloud.mean(0), centre, atol=1e-6)
    rel_before = np.linalg.inv(s.grasp) @ np.c_[s.cloud, np.ones(len(s.cloud))].T
    rel_after = np.linalg.inv(grasp) @ np.c_[cloud, np.ones(len(cloud))].T
    assert np.allclose(rel_before, rel_after, atol=1e-5)
    assert np.allclose(grasp[:3, 2], s.grasp[:3, 2], atol=1e-6)   # a top-down approach stays top-down


def test_multi_grasp_samples_feed_positives_to_the_generator_and_all_to_qgeo():
    from ovgrasp_studio.generation.qgeo import QGeoConfig
    from ovgrasp_studio.generation.train import qgeo_batch

    base = samples(1)[0]
    grasps = np.stack([base.grasp.copy() for _ in range(5)])
    grasps[:, 0, 3] += np.arange(5) * 0.01                   # five distinct grasps of one cloud
    labels = np.array([1, 0, 1, 0, 0], np.float32)
    s = GraspSample(base.cloud, grasps, labels)
    cfg = tiny_generator_config()
    _, poses = generator_batch([s], cfg, np.random.default_rng(0), augment_yaw=False, grasps_per_cloud=6)
    assert poses.shape == (1, 6, 4, 4)
    frame = NormalisedFrame.from_cloud(base.cloud, cfg.scale_m, cfg.canonical_yaw)
    used = {round(float(x), 4) for x in frame.points_to_world(poses[0, :, :3, 3].double().numpy())[:, 0]}
    positives = {round(float(x), 4) for x in grasps[labels == 1, 0, 3]}   # TCP x = hand x (top-down grasp)
    assert used == positives
    points, feats, lab = qgeo_batch([s], QGeoConfig(num_local_points=16), torch.Generator().manual_seed(0))
    assert points.shape == (5, 16, 3) and lab.tolist() == labels.tolist()
    sub = qgeo_batch([s], QGeoConfig(num_local_points=16), torch.Generator(), np.random.default_rng(0), 3)
    assert sub[0].shape[0] == 3
    with pytest.raises(InvalidInputError, match="label shape"):
        InMemoryGraspDataset([GraspSample(base.cloud, grasps, labels[:3])])


def test_loss_curve_plot_is_written(tmp_path):
    from ovgrasp_studio.generation.plots import save_loss_curve, smooth

    assert np.allclose(smooth(np.array([1.0, 3.0, 5.0, 7.0]), 2), [1.0, 2.0, 4.0, 6.0])
    history = {"loss": np.linspace(5, 1, 40), "loss_t": np.linspace(3, 0.5, 40), "lr": np.ones(40)}
    out = save_loss_curve(history, tmp_path / "curve.png", window=5)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(InvalidInputError):
        save_loss_curve({"lr": np.ones(3)}, tmp_path / "x.png")


def test_warmup_ramps_the_lr_and_checkpoints_arrive_on_schedule():
    data = InMemoryGraspDataset(samples())
    seen = []
    cfg = TrainConfig(batch_size=2, grasps_per_cloud=2, warmup_steps=3, checkpoint_every=2)
    result = train_generator(data, tiny_generator_config(), cfg, steps=5, progress=False,
                             on_checkpoint=lambda partial: seen.append((partial.steps, len(partial.history["loss"]),
                                                                        partial.model.training)))
    lr = result.history["lr"]
    assert lr[0] == pytest.approx(1e-4 / 3, rel=1e-5) and lr[1] == pytest.approx(2e-4 / 3 * 0.5 * (1 + np.cos(np.pi / 5)), rel=1e-5)
    assert seen == [(2, 2, False), (4, 4, False)]     # not at the end: the caller saves the final model itself
    assert not result.model.training


def test_draw_weights_steer_which_positives_the_generator_sees():
    base = samples(1)[0]
    grasps = np.stack([base.grasp.copy() for _ in range(4)])
    grasps[:, 0, 3] += np.arange(4) * 0.01
    labels = np.array([1, 1, 0, 1], np.float32)
    weights = np.array([8.0, 1.0, 50.0, 1.0])          # the negative's weight must not matter
    cfg = tiny_generator_config()
    frame = NormalisedFrame.from_cloud(base.cloud, cfg.scale_m, cfg.canonical_yaw)
    _, poses = generator_batch([GraspSample(base.cloud, grasps, labels, weight=weights)], cfg,
                               np.random.default_rng(0), augment_yaw=False, grasps_per_cloud=2000)
    x = frame.points_to_world(poses[0, :, :3, 3].double().numpy())[:, 0]
    picked = np.round((x - grasps[0, 0, 3]) / 0.01).astype(int)
    share = np.bincount(picked, minlength=4) / len(picked)
    assert share[2] == 0 and abs(share[0] - 0.8) < 0.04 and abs(share[1] - 0.1) < 0.03
    with pytest.raises(InvalidInputError, match="positive weight"):
        GraspSample(base.cloud, grasps, labels, weight=np.array([1.0, 0.0, 1.0, 1.0])).draw_weights()


def test_a_device_torch_cannot_use_is_a_clear_error_before_any_work():
    from ovgrasp_studio.generation.train import TrainConfig, check_device
    from ovgrasp_studio.training import train

    check_device("cpu")
    with pytest.raises(InvalidInputError, match="unknown torch device"):
        check_device("warp-drive")
    if not torch.cuda.is_available():
        with pytest.raises(InvalidInputError, match="no usable CUDA"):
            train("generator", "no/such/data", config=TrainConfig(device="cuda"))
