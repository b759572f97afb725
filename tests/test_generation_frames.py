"""The normalised object-centred frame: round trips, canonical yaw, TCP translation."""

import numpy as np
import pytest
import torch

from ovgrasp_studio.generation.frames import NormalisedFrame, canonical_yaw_rotation
from ovgrasp_studio.gripper import TCP_Z
from ovgrasp_studio.lie.so3 import random_rotations


def yaw(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def l_shape(n=400, seed=0):
    """An asymmetric object: a 12 x 2 cm bar with a 4 cm stub at one end (third moment != 0)."""
    rng = np.random.default_rng(seed)
    bar = rng.uniform([-0.06, -0.01, 0], [0.06, 0.01, 0.03], (n, 3))
    stub = rng.uniform([0.04, 0.01, 0], [0.06, 0.05, 0.03], (n // 4, 3))
    return np.concatenate([bar, stub]) + [0.5, 0.1, 0.0]


def test_canonical_yaw_undoes_a_rotation_about_the_vertical():
    cloud = l_shape()
    centre = cloud.mean(0)
    ref = NormalisedFrame.from_cloud(cloud, 0.1, canonical_yaw=True).points_to_normalised(cloud)
    for angle in (0.3, 1.9, -2.7):
        turned = (cloud - centre) @ yaw(angle).T + centre + [0.2, -0.1, 0.0]
        frame = NormalisedFrame.from_cloud(turned, 0.1, canonical_yaw=True)
        assert np.allclose(frame.points_to_normalised(turned), ref, atol=1e-9)
        q = frame.rotation
        assert np.allclose(q.T @ q, np.eye(3)) and np.isclose(np.linalg.det(q), 1) and np.allclose(q[:, 2], [0, 0, 1])


def test_principal_axis_points_along_x_with_positive_third_moment():
    cloud = l_shape()
    norm = NormalisedFrame.from_cloud(cloud, 0.1, canonical_yaw=True).points_to_normalised(cloud)
    assert np.var(norm[:, 0]) > np.var(norm[:, 1])
    assert np.mean(norm[:, 0] ** 3) > 0
    assert np.allclose(canonical_yaw_rotation(np.zeros((5, 3))), np.eye(3))   # degenerate: deterministic


@pytest.mark.parametrize("canonical", [True, False])
def test_pose_round_trip_and_tcp_convention(canonical):
    cloud = l_shape()
    frame = NormalisedFrame.from_cloud(cloud, 0.1, canonical_yaw=canonical)
    if not canonical:
        assert np.array_equal(frame.rotation, np.eye(3))
    rng = np.random.default_rng(1)
    poses = np.tile(np.eye(4), (6, 1, 1))
    poses[:, :3, :3] = random_rotations(6, rng)
    poses[:, :3, 3] = rng.normal(size=(6, 3)) * 0.1
    poses_t = torch.from_numpy(poses)
    norm = frame.poses_to_normalised(poses_t)
    tcp = poses[:, :3, 3] + TCP_Z * poses[:, :3, 2]
    assert np.allclose(norm[:, :3, 3].numpy(), frame.points_to_normalised(tcp))
    assert np.allclose(norm[:, :3, :3].numpy(), frame.rotation.T @ poses[:, :3, :3])
    assert torch.allclose(frame.poses_to_world(norm), poses_t, atol=1e-12)
    assert np.allclose(frame.points_to_world(frame.points_to_normalised(cloud)), cloud)
    # numpy and torch give the same points
    assert np.allclose(frame.points_to_normalised(torch.from_numpy(cloud)).numpy(), frame.points_to_normalised(cloud))


def test_sample_grasps_with_canonical_yaw_is_equivariant_to_turning_the_scene():
    """With canonical_yaw, turning cloud about the vertical turns every sampled grasp with it."""
    import dataclasses

    from ovgrasp_studio.generation.model import GraspDiffusionModel, tiny_generator_config
    from ovgrasp_studio.generation.sampling import sample_grasps

    torch.manual_seed(0)
    model = GraspDiffusionModel(dataclasses.replace(tiny_generator_config(), canonical_yaw=True)).eval()
    cloud = l_shape(200).astype(np.float32)
    centre = cloud.mean(0)
    q = yaw(1.1)
    turned = ((cloud - centre) @ q.T + centre).astype(np.float32)
    a = sample_grasps(model, cloud, num_candidates=6, num_steps=3, seed=2)
    b = sample_grasps(model, turned, num_candidates=6, num_steps=3, seed=2)
    expect_rot = q @ a.poses[:, :3, :3]
    expect_t = (a.poses[:, :3, 3] - centre) @ q.T + centre
    assert np.allclose(b.poses[:, :3, :3], expect_rot, atol=2e-4)
    assert np.allclose(b.poses[:, :3, 3], expect_t, atol=2e-4)
