import json

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.cloud import PointCloud


def cloud(n=100, seed=0, **kw):
    rng = np.random.default_rng(seed)
    return PointCloud(points=rng.normal(size=(n, 3)), colors=rng.integers(0, 255, (n, 3), dtype=np.uint8),
                      object_id=np.zeros(n, np.int32), part_id=rng.integers(0, 3, n).astype(np.int32), **kw)


def test_valid_cloud_is_normalised_to_float32_with_gray_default_colors():
    pc = PointCloud(points=np.zeros((64, 3)) + np.arange(64)[:, None])
    assert pc.points.dtype == np.float32 and pc.points.shape == (64, 3)
    assert pc.colors.dtype == np.uint8 and (pc.colors == 128).all()
    assert pc.object_id is None and pc.part_id is None and len(pc) == 64


@pytest.mark.parametrize("bad, words", [(np.nan, "NaN"), (np.inf, "inf")])
def test_nonfinite_points_are_rejected_with_a_hint(bad, words):
    points = np.zeros((100, 3))
    points[17, 1] = bad
    with pytest.raises(InvalidInputError, match=words) as e:
        PointCloud(points=points)
    assert "index 17" in str(e.value) and e.value.hint


def test_empty_and_too_small_clouds_are_rejected():
    with pytest.raises(InvalidInputError, match="empty"):
        PointCloud(points=np.zeros((0, 3)))
    with pytest.raises(InvalidInputError, match="fewer than the minimum of 64") as e:
        PointCloud(points=np.zeros((10, 3)))
    assert e.value.hint
    assert len(PointCloud(points=np.zeros((10, 3)), min_points=5)) == 10


@pytest.mark.parametrize("kwargs, words", [
    (dict(points=np.zeros((100, 2))), r"shape \(100, 2\)"),
    (dict(points=np.zeros((100, 3), dtype=np.int64)), "floating-point"),
    (dict(points=np.zeros(300)), "shape"),
    (dict(points=np.zeros((100, 3)), colors=np.zeros((100, 3))), "uint8"),
    (dict(points=np.zeros((100, 3)), colors=np.zeros((99, 3), np.uint8)), "colors have shape"),
    (dict(points=np.zeros((100, 3)), object_id=np.zeros(99, np.int32)), "object_id has shape"),
    (dict(points=np.zeros((100, 3)), part_id=np.zeros(100)), "integer"),
    (dict(points=np.zeros((100, 3)), normals=np.full((100, 3), np.nan)), "normals"),
])
def test_wrong_shapes_and_dtypes_say_what_is_wrong(kwargs, words):
    with pytest.raises(InvalidInputError, match=words):
        PointCloud(**kwargs)


def test_subset_keeps_every_attribute_aligned():
    pc = cloud(100, normals=np.tile([0, 0, 1.0], (100, 1)))
    idx = np.array([5, 3, 3, 99] + list(range(60)))
    sub = pc.subset(idx)
    for name in ("points", "colors", "object_id", "part_id", "normals"):
        np.testing.assert_array_equal(getattr(sub, name), getattr(pc, name)[idx])
    mask = pc.points[:, 0] > -10
    assert len(pc.subset(mask)) == 100
    with pytest.raises(InvalidInputError, match="out of range"):
        pc.subset([100])
    with pytest.raises(InvalidInputError, match="boolean mask"):
        pc.subset(np.ones(5, bool))
    with pytest.raises(InvalidInputError, match="fewer than the minimum"):
        pc.subset([1, 2, 3])
    assert len(pc.subset([1, 2, 3], min_points=1)) == 3


def test_transform_moves_points_and_rotates_normals():
    pc = cloud(100, normals=np.tile([1.0, 0, 0], (100, 1)))
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # 90 deg about z
    T[:3, 3] = [1, 2, 3]
    moved = pc.transform(T)
    expected = pc.points @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(moved.points, expected, atol=1e-6)
    np.testing.assert_allclose(moved.normals, np.tile([0, 1.0, 0], (100, 1)), atol=1e-6)
    np.testing.assert_array_equal(moved.part_id, pc.part_id)
    scale = np.diag([2.0, 1, 1, 1])
    with pytest.raises(InvalidInputError, match="not rigid"):
        pc.transform(scale)
    with pytest.raises(InvalidInputError, match="4x4"):
        pc.transform(np.eye(3))


def test_arrays_round_trip():
    pc = cloud(80)
    back = PointCloud.from_arrays(pc.to_arrays())
    for name in ("points", "colors", "object_id", "part_id"):
        np.testing.assert_array_equal(getattr(back, name), getattr(pc, name))
    assert back.normals is None and "normals" not in pc.to_arrays()
    with pytest.raises(InvalidInputError, match="no 'points'"):
        PointCloud.from_arrays({"colors": pc.colors})
    json.dumps({k: v.shape for k, v in pc.to_arrays().items()})  # plain arrays, nothing exotic
