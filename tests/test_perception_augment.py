import math

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.augment import (AugmentConfig, augment_cloud, gaussian_noise, planar_crop,
                                               point_dropout, random_rotation)
from ovgrasp_studio.perception.cloud import PointCloud


def cloud(n=5000):
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.05, 0.05, (n, 3)) + [0.1, 0.2, 0.05]
    # part_id holds each point's index here, so a test can tell which source point survived
    return PointCloud(points=pts, part_id=np.arange(n, dtype=np.int32), object_id=np.zeros(n, np.int32))


def test_rotation_is_rigid_about_the_centroid_and_returned():
    pc = cloud()
    out, T = random_rotation(pc, np.random.default_rng(1), rotate_z=True, max_tilt=math.radians(5))
    np.testing.assert_allclose(out.points, pc.points @ T[:3, :3].T + T[:3, 3], atol=1e-6)
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(out.points.mean(0), pc.points.mean(0), atol=1e-6)
    tilt = math.acos(np.clip(T[2, 2], -1, 1))
    assert tilt <= math.radians(5) + 1e-9
    yaw_only, T2 = random_rotation(pc, np.random.default_rng(1), rotate_z=True, max_tilt=0.0)
    np.testing.assert_allclose(yaw_only.points[:, 2], pc.points[:, 2], atol=1e-6)
    assert not np.allclose(T2[:2, :2], np.eye(2))


def test_dropout_and_crop_remove_a_bounded_fraction():
    pc = cloud()
    for seed in range(5):
        rng = np.random.default_rng(seed)
        d = point_dropout(pc, rng, 0.2)
        assert 0.75 * len(pc) <= len(d) <= len(pc)
        c = planar_crop(pc, rng, 0.3)
        assert 0.69 * len(pc) <= len(c) <= len(pc)
    # a crop is a planar cut: a separating plane exists between kept and removed points
    rng = np.random.default_rng(3)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    c = planar_crop(pc, np.random.default_rng(3), 0.3)
    h = pc.points @ direction.astype(np.float32)
    kept = np.zeros(len(pc), bool)
    kept[c.part_id] = True
    assert (~kept).any() and h[~kept].min() > h[kept].max()
    with pytest.raises(InvalidInputError):
        point_dropout(pc, rng, 1.0)


def test_noise_has_the_requested_scale():
    pc = cloud()
    out = gaussian_noise(pc, np.random.default_rng(0), 0.003)
    assert np.std(out.points - pc.points) == pytest.approx(0.003, rel=0.05)
    np.testing.assert_array_equal(out.part_id, pc.part_id)
    with pytest.raises(InvalidInputError):
        gaussian_noise(pc, np.random.default_rng(0), -1.0)


def test_augment_is_deterministic_for_a_seed_and_labels_follow_points():
    pc = cloud()
    cfg = AugmentConfig(crop_probability=1.0)
    a, Ta = augment_cloud(pc, cfg, np.random.default_rng(5))
    b, Tb = augment_cloud(pc, cfg, np.random.default_rng(5))
    c, _ = augment_cloud(pc, cfg, np.random.default_rng(6))
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(Ta, Tb)
    assert len(a) != len(c) or not np.array_equal(a.points, c.points)
    # undo the rotation: each point is within a few noise sigmas of its source point
    inv = np.linalg.inv(Ta)
    back = a.points @ inv[:3, :3].T + inv[:3, 3]
    assert len(a) < len(pc)
    d = np.linalg.norm(back - pc.points[a.part_id], axis=1)
    assert np.percentile(d, 99) < 5 * cfg.noise_std * math.sqrt(3)
    assert np.std(back - pc.points[a.part_id]) == pytest.approx(cfg.noise_std, rel=0.1)


def test_config_validation():
    with pytest.raises(InvalidInputError, match="dropout"):
        AugmentConfig(dropout=1.5)
    with pytest.raises(InvalidInputError, match="crop_probability"):
        AugmentConfig(crop_probability=2.0)
    with pytest.raises(InvalidInputError):
        AugmentConfig(noise_std=-0.1)
