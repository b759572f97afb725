import importlib.util
import json

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.augment import AugmentConfig
from ovgrasp_studio.perception.camera import Intrinsics, default_view
from ovgrasp_studio.perception.observe import Observation, observe
from support.toys import toy_box, toy_mug

SMALL = (320, 240)


@pytest.fixture(scope="module")
def obs():
    return observe([toy_mug(), toy_box()], seed=0, n_points=1024, image_size=SMALL)


def test_observation_fields_have_the_documented_types(obs):
    H, W = SMALL[1], SMALL[0]
    assert obs.rgb.shape == (H, W, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (H, W) and obs.depth.dtype == np.float32
    assert obs.segmentation.shape == (H, W) and obs.segmentation.dtype == np.int32
    assert set(np.unique(obs.segmentation)) >= {-2, 0, 1}
    assert len(obs.cloud) == 1024 and len(np.unique(obs.cloud.points, axis=0)) == 1024
    assert set(np.unique(obs.cloud.object_id)) == {0, 1}     # table removed, both objects seen
    assert obs.object_names == ("toy/mug", "toy/box") and obs.object_poses.shape == (2, 4, 4)
    np.testing.assert_array_equal(obs.cloud_transform, np.eye(4))
    # the cloud is where the camera sees it: points project onto their object's pixels
    uv, z = obs.camera.project(obs.cloud.points)
    u, v = np.round(uv).astype(int).T
    np.testing.assert_allclose(z, obs.depth[v, u], atol=1e-4)
    assert np.mean(obs.segmentation[v, u] == obs.cloud.object_id) > 0.999


def test_same_seed_same_observation_other_seed_other_scene(obs):
    again = observe([toy_mug(), toy_box()], seed=0, n_points=1024, image_size=SMALL)
    for name in ("rgb", "depth", "segmentation", "object_poses"):
        np.testing.assert_array_equal(getattr(again, name), getattr(obs, name))
    np.testing.assert_array_equal(again.cloud.points, obs.cloud.points)
    other = observe([toy_mug(), toy_box()], seed=1, n_points=1024, image_size=SMALL)
    assert not np.array_equal(other.object_poses, obs.object_poses)


def test_save_load_round_trip(tmp_path, obs):
    json.dumps(obs.to_record())   # JSON-able as the session store needs
    obs.save(tmp_path)
    back = Observation.load(tmp_path)
    for name in ("rgb", "depth", "segmentation", "part_segmentation", "object_poses", "cloud_transform"):
        np.testing.assert_array_equal(getattr(back, name), getattr(obs, name))
    np.testing.assert_array_equal(back.cloud.points, obs.cloud.points)
    np.testing.assert_array_equal(back.cloud.part_id, obs.cloud.part_id)
    np.testing.assert_array_equal(back.camera.pose, obs.camera.pose)
    assert back.object_names == obs.object_names and back.camera.intrinsics == obs.camera.intrinsics
    with pytest.raises(InvalidInputError, match="lack"):
        Observation.from_arrays({"rgb": obs.rgb}, obs.to_record())


def test_augmented_observation_reports_its_transform():
    aug = AugmentConfig(crop_probability=0.0)
    a = observe(toy_mug(), np.eye(4), seed=3, n_points=512, image_size=SMALL, augment=aug, shadows=False)
    plain = observe(toy_mug(), np.eye(4), seed=3, n_points=512, image_size=SMALL, shadows=False)
    assert not np.allclose(a.camera.pose, plain.camera.pose)        # random view
    T = a.cloud_transform
    assert not np.allclose(T, np.eye(4))
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
    # undoing the transform puts the cloud back in front of its camera, within the noise
    inv = np.linalg.inv(T)
    world = a.cloud.points @ inv[:3, :3].T + inv[:3, 3]
    uv, z = a.camera.project(world)
    u, v = np.clip(np.round(uv).astype(int), 0, [SMALL[0] - 1, SMALL[1] - 1]).T
    assert np.median(np.abs(z - a.depth[v, u])) < 0.005


def test_explicit_camera_and_bad_requests():
    cam = default_view([0, 0, 0.05], intrinsics=Intrinsics.from_fov(width=160, height=120))
    o = observe(toy_box(), np.eye(4), camera=cam, n_points=256, shadows=False)
    assert o.rgb.shape == (120, 160, 3) and o.camera is cam
    with pytest.raises(InvalidInputError, match="differs from the camera"):
        observe(toy_box(), np.eye(4), camera=cam, image_size=(640, 480))
    with pytest.raises(InvalidInputError, match="too few points"):
        observe(toy_box(), np.eye(4), camera=cam, n_points=100_000, shadows=False)
    o = observe(toy_box(), np.eye(4), camera=cam, n_points=100_000, allow_repeats=True, shadows=False)
    assert len(o.cloud) == 100_000
    with pytest.raises(InvalidInputError, match="expected 1 poses"):
        observe(toy_box(), np.eye(4)[None].repeat(3, 0))


@pytest.mark.skipif(importlib.util.find_spec("ovgrasp_studio.objects.library") is None,
                    reason="object library not built yet")
def test_library_names_are_accepted():
    o = observe("mug/003", seed=0, n_points=512, image_size=SMALL, shadows=False)
    assert o.object_names == ("mug/003",) and len(o.cloud) == 512
