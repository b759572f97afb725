"""The depth sensor model: axial noise growing with depth, dropouts at grazing angles and
edges, disparity quantisation, flying pixels removed by the outlier filter."""

from __future__ import annotations

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.cloud import PointCloud
from ovgrasp_studio.perception.depth_noise import SENSOR, DepthNoise, apply_depth_noise, incidence_angles
from ovgrasp_studio.perception.outliers import remove_outliers

F, C = 500.0, 64.0


def wall(z: float, tilt_deg: float = 0.0, size: int = 128) -> np.ndarray:
    """A plane facing the camera at depth z, tilted about the image's vertical axis."""
    u = (np.arange(size) - C) / F
    slope = np.tan(np.radians(tilt_deg))
    depth = z / (1.0 - slope * u)                              # ray x = u z meets z = z0 + slope x
    return np.tile(depth, (size, 1)).astype(np.float32)


def noisy(depth, model=SENSOR, seed=0):
    return apply_depth_noise(depth, F, F, C, C, np.random.default_rng(seed), model)


def test_axial_noise_grows_with_depth_squared():
    axial = DepthNoise(lateral_px=0, edge_dropout=0, subpixel=1e6)
    def spread(z):
        out = noisy(wall(z), axial)
        return float(np.std((out - wall(z))[out > 0]))

    near, far = spread(0.5), spread(2.0)
    expect = [axial.axial_a_m + axial.axial_b_m * (z - axial.axial_z0_m) ** 2 for z in (0.5, 2.0)]
    assert near == pytest.approx(expect[0], rel=0.1) and far == pytest.approx(expect[1], rel=0.1)


def test_grazing_surfaces_lose_their_returns_and_facing_ones_keep_them():
    angles = incidence_angles(wall(0.6, 84.0), F, F, C, C)
    assert np.nanmedian(angles) == pytest.approx(np.radians(84.0), abs=np.radians(3))
    facing, grazing = ((noisy(wall(0.6, t)) == 0).mean() for t in (0.0, 84.0))
    assert facing < 0.01 and grazing > 0.4


def test_depth_edges_drop_some_returns_and_depth_is_quantised_in_disparity():
    d = wall(0.6)
    d[:, 64:] = 1.2                                            # a step: a depth edge down the middle
    out = noisy(d, DepthNoise(lateral_px=0, axial_a_m=0, axial_b_m=0, axial_angle_m=0))
    assert (out[:, 63:65] == 0).mean() > 0.3 and (out[:, 10:50] == 0).mean() < 0.01
    fb = SENSOR.focal_px * SENSOR.baseline_m
    disparity = fb / out[:, 10:50]
    np.testing.assert_allclose(disparity * SENSOR.subpixel, np.rint(disparity * SENSOR.subpixel), atol=1e-3)


def test_no_return_stays_no_return_and_the_same_seed_gives_the_same_image():
    d = wall(0.8)
    d[:20] = 0.0
    assert (noisy(d)[:15] == 0).all()         # lateral jitter moves the border by a pixel or two, no more
    np.testing.assert_array_equal(noisy(d, seed=3), noisy(d, seed=3))
    assert not np.array_equal(noisy(d, seed=3), noisy(d, seed=4))
    with pytest.raises(InvalidInputError):
        DepthNoise(edge_dropout=2.0)


def test_the_outlier_filter_removes_flying_pixels_and_keeps_the_surface():
    rng = np.random.default_rng(0)
    surface = rng.uniform(-0.05, 0.05, (3000, 3)) * [1, 1, 0.02]
    flying = rng.uniform(-0.05, 0.05, (20, 3)) + [0, 0, 0.3]
    cloud = PointCloud(points=np.concatenate([surface, flying]).astype(np.float32), min_points=1)
    kept = remove_outliers(cloud).points
    assert len(kept) >= 0.97 * 3000 and (kept[:, 2] > 0.1).sum() == 0


def test_noise_levels_scale_the_axial_noise_and_the_jitter_only():
    base = DepthNoise(lateral_px=0, edge_dropout=0, subpixel=1e6)
    twice = base.scaled(2.0)
    assert (twice.axial_a_m, twice.grazing_start_deg, twice.edge_dropout) == (2 * base.axial_a_m, 75.0, 0.0)
    assert SENSOR.scaled(3.0).lateral_px == pytest.approx(3 * SENSOR.lateral_px) and SENSOR.scaled(1.0) == SENSOR
    z = wall(0.8)
    spread = [np.std(noisy(z, m, seed=1)[20:-20, 20:-20] - 0.8) for m in (base, twice)]
    assert spread[1] == pytest.approx(2 * spread[0], rel=0.1)
    with pytest.raises(InvalidInputError, match="scale"):
        SENSOR.scaled(-1.0)
