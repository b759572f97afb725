import numpy as np
import pytest
from scipy.spatial import cKDTree

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.cloud import PointCloud
from ovgrasp_studio.perception.downsample import (downsample, farthest_point_indices, farthest_point_sample,
                                                  voxel_downsample)


def dense_cloud(n=20000, seed=0):
    rng = np.random.default_rng(seed)
    # clumped on purpose: a dense blob plus a sparse sheet, where random sampling leaves holes
    blob = rng.normal(0, 0.01, (int(n * 0.9), 3))
    sheet = np.c_[rng.uniform(-0.1, 0.1, (n - len(blob), 2)), np.zeros(n - len(blob))]
    pts = np.vstack([blob, sheet])
    return PointCloud(points=pts, part_id=(pts[:, 2] == 0).astype(np.int32))


def test_fps_returns_exactly_n_distinct_points():
    pc = dense_cloud()
    out = farthest_point_sample(pc, 4096, rng=0)
    assert len(out) == 4096
    assert len(np.unique(out.points, axis=0)) == 4096


def test_fps_spreads_points_better_than_random_sampling():
    pc = dense_cloud()
    idx = farthest_point_indices(pc.points, 512, 0)
    rand = np.random.default_rng(0).choice(len(pc), 512, replace=False)
    tree = cKDTree(pc.points)

    def coverage(sel):  # the largest distance from any point to the sample
        return cKDTree(pc.points[sel]).query(pc.points)[0].max()

    def spacing(sel):
        return cKDTree(pc.points[sel]).query(pc.points[sel], k=2)[0][:, 1].min()

    assert coverage(idx) < 0.5 * coverage(rand)
    assert spacing(idx) > 5 * spacing(rand)
    # FPS's defining property: each new point is the farthest from those chosen before it
    chosen = pc.points[idx[:20]]
    d = np.linalg.norm(pc.points[:, None] - chosen[None, :19], axis=2).min(axis=1)
    assert np.isclose(d.max(), d[idx[19]])
    assert tree.n == len(pc)


def test_fps_is_seeded():
    pc = dense_cloud(5000)
    a = farthest_point_indices(pc.points, 256, 7)
    b = farthest_point_indices(pc.points, 256, np.random.default_rng(7))
    c = farthest_point_indices(pc.points, 256, 8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_duplicate_coordinates_never_give_repeated_indices():
    pts = np.repeat(np.random.default_rng(0).normal(size=(50, 3)), 4, axis=0)   # 200 points, 50 places
    idx = farthest_point_indices(pts, 120, 0)
    assert len(set(idx.tolist())) == 120
    assert len(np.unique(pts[idx[:50]], axis=0)) == 50   # all distinct places come first


def test_too_few_points_is_an_error_unless_repeats_are_allowed():
    pc = PointCloud(points=np.random.default_rng(0).normal(size=(100, 3)))
    with pytest.raises(InvalidInputError, match="cannot downsample 100 points to 4096") as e:
        farthest_point_sample(pc, 4096)
    assert "allow_repeats" in e.value.hint
    out = farthest_point_sample(pc, 4096, allow_repeats=True, rng=1)
    assert len(out) == 4096
    assert len(np.unique(out.points, axis=0)) == 100   # every original point kept
    with pytest.raises(InvalidInputError, match="positive"):
        farthest_point_sample(pc, 0)


def test_voxel_grid_keeps_one_real_point_per_voxel():
    pc = dense_cloud(20000)
    size = 0.01
    out = voxel_downsample(pc, size)
    keys = lambda p: {tuple(k) for k in np.floor((p - pc.points.min(0)) / size).astype(int)}  # noqa: E731
    assert keys(out.points) == keys(pc.points)           # every occupied voxel represented
    assert len(out) == len(keys(pc.points))               # exactly once
    assert cKDTree(pc.points).query(out.points)[0].max() == 0.0   # representatives are real points
    with pytest.raises(InvalidInputError, match="voxel size"):
        voxel_downsample(pc, 0.0)
    both = downsample(pc, 300, method="voxel", voxel_size=size)
    assert len(both) == 300
    with pytest.raises(InvalidInputError, match="unknown downsampling"):
        downsample(pc, 300, method="random")
