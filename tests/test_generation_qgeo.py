"""Q_geo: local crop in the grasp frame, scores in [0, 1], BCE, a few training steps."""

import numpy as np
import pytest
import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation.dataset import GraspSample, InMemoryGraspDataset
from ovgrasp_studio.generation.qgeo import QGeo, QGeoConfig, qgeo_inputs, qgeo_loss, score_grasps
from ovgrasp_studio.generation.train import TrainConfig, evaluate_qgeo, train_discriminator
from ovgrasp_studio.gripper import TCP_Z, pose_from_tcp
from ovgrasp_studio.lie.so3 import random_rotations

SMALL = QGeoConfig(num_local_points=64, point_mlp=(32, 64), head_mlp=(64,))


def random_poses(k, seed=0, spread=0.05):
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4, dtype=np.float32), (k, 1, 1))
    poses[:, :3, :3] = random_rotations(k, rng)
    poses[:, :3, 3] = rng.normal(size=(k, 3)) * spread
    return poses


def test_local_crop_is_in_the_grasp_frame_and_fixed_size():
    cfg = QGeoConfig(num_local_points=32)
    pose = pose_from_tcp(np.array([0.3, 0.1, 0.2]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    tcp = pose[:3, 3] + TCP_Z * pose[:3, 2]
    # Three points near the TCP (2 cm along approach, 1 cm along closing, at the TCP) and one far away.
    cloud = np.stack([tcp + 0.02 * pose[:3, 2], tcp + 0.01 * pose[:3, 1], tcp, tcp + [0.5, 0, 0]]).astype(np.float32)
    pts, feats = qgeo_inputs(torch.from_numpy(pose[None]), torch.from_numpy(cloud), cfg)
    assert pts.shape == (1, 32, 3) and feats.shape == (1, 7)
    got = {tuple(round(float(x), 4) + 0.0 for x in p * cfg.crop_radius_m) for p in pts[0].numpy()}
    assert got == {(0.0, 0.0, 0.02), (0.0, 0.01, 0.0), (0.0, 0.0, 0.0)}  # repeats fill the 32 slots
    assert feats[0, 6] == pytest.approx(3 / 4)                        # occupancy
    assert np.allclose(feats[0, :3].numpy(), pose[:3, :3].T @ [0, 0, -1], atol=1e-6)  # gravity, grasp frame
    # No point in range: zeros and occupancy 0.
    empty, feats = qgeo_inputs(torch.from_numpy(pose[None]), torch.from_numpy(cloud[3:] + 1.0), cfg)
    assert torch.count_nonzero(empty) == 0 and float(feats[0, 6]) == 0.0


def test_crop_samples_a_uniform_subset_when_many_points_are_in_range():
    cfg = QGeoConfig(num_local_points=16)
    cloud = np.random.default_rng(0).normal(size=(2000, 3)).astype(np.float32) * 0.02
    pose = random_poses(1, spread=0.0)
    pose[0, :3, 3] -= TCP_Z * pose[0, :3, 2]      # TCP at the origin
    pts, _ = qgeo_inputs(torch.from_numpy(pose), torch.from_numpy(cloud), cfg, torch.Generator().manual_seed(0))
    assert len({tuple(p) for p in pts[0].numpy()}) == 16            # distinct points, no repeats
    assert float(pts.norm(dim=-1).max()) <= 1.0 + 1e-6


def test_scores_are_in_unit_interval_and_batched():
    torch.manual_seed(0)
    model = QGeo(SMALL)
    cloud = np.random.default_rng(1).normal(size=(500, 3)).astype(np.float32) * 0.04
    scores = score_grasps(model, cloud, random_poses(37), batch_size=10)
    assert scores.shape == (37,) and scores.dtype == np.float32
    assert np.all((scores >= 0) & (scores <= 1)) and np.ptp(scores) > 0
    assert np.array_equal(scores, score_grasps(model, cloud, random_poses(37), batch_size=10))  # seeded crop
    assert np.allclose(scores, score_grasps(model, cloud, random_poses(37)), atol=1e-5)        # batching
    with pytest.raises(InvalidInputError):
        score_grasps(model, cloud, np.zeros((3, 3, 3)))
    with pytest.raises(InvalidInputError):
        score_grasps(model, np.zeros((0, 3)), random_poses(2))


def test_qgeo_loss_is_binary_cross_entropy():
    logits = torch.tensor([2.0, -1.0, 0.3])
    labels = torch.tensor([1.0, 0.0, 0.0])
    p = torch.sigmoid(logits)
    manual = -(labels * p.log() + (1 - labels) * (1 - p).log()).mean()
    assert float(qgeo_loss(logits, labels)) == pytest.approx(float(manual), rel=1e-6)


def _separable_dataset(n=48):
    """Positives close on a 3 cm ball between the fingers; negatives close on air."""
    rng = np.random.default_rng(0)
    ball = rng.normal(size=(400, 3))
    ball = (0.015 * ball / np.linalg.norm(ball, axis=1, keepdims=True)).astype(np.float32)
    samples = []
    for i in range(n):
        pose = random_poses(1, seed=i, spread=0.0)[0]
        tcp = pose[:3, 3] + TCP_Z * pose[:3, 2]
        offset = np.zeros(3) if i % 2 == 0 else pose[:3, 2] * -0.2   # negatives: ball 20 cm behind the palm
        samples.append(GraspSample((ball + tcp + offset).astype(np.float32), pose, float(i % 2 == 0)))
    return InMemoryGraspDataset(samples)


def test_a_few_training_steps_learn_a_separable_toy_problem():
    data = _separable_dataset()
    result = train_discriminator(data, SMALL, TrainConfig(lr=3e-3, batch_size=16), steps=30, progress=False)
    h = result.history
    assert h["loss"].shape == (30,) and h["accuracy"].shape == (30,)
    assert h["loss"][-5:].mean() < 0.5 * h["loss"][:5].mean()
    metrics = evaluate_qgeo(result.model, data)
    assert metrics["accuracy"] == 1.0 and metrics["n"] == 48 and metrics["positives"] == 24
