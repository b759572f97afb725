import json
import math

import mujoco
import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.perception.camera import (Camera, Intrinsics, ViewRange, default_view, framing_view,
                                              random_views, rotation_to_quat)


def quat_to_mat(q):
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=np.float64))
    return m.reshape(3, 3)


def test_intrinsics_from_vertical_fov():
    K = Intrinsics.from_fov(math.radians(60), 640, 480)
    assert K.fx == K.fy == pytest.approx(240 / math.tan(math.radians(30)))
    assert (K.cx, K.cy) == (319.5, 239.5)
    assert K.fov_y == pytest.approx(math.radians(60))
    assert Intrinsics.from_dict(json.loads(json.dumps(K.to_dict()))) == K
    with pytest.raises(InvalidInputError, match="field of view"):
        Intrinsics.from_fov(60.0)  # degrees by mistake
    with pytest.raises(InvalidInputError, match="positive focal"):
        Intrinsics(-1, 1, 0, 0, 640, 480)
    with pytest.raises(InvalidInputError, match="malformed"):
        Intrinsics.from_dict({"fx": 1})


def test_look_at_centres_the_target_with_world_up_as_image_up():
    cam = Camera.look_at(eye=[0.5, -0.4, 0.6], target=[0.0, 0.1, 0.05])
    uv, z = cam.project([[0.0, 0.1, 0.05], [0.0, 0.1, 0.15]])
    K = cam.intrinsics
    np.testing.assert_allclose(uv[0], [K.cx, K.cy], atol=1e-9)
    assert z[0] == pytest.approx(np.linalg.norm([0.5, -0.5, 0.55]))
    assert uv[1, 1] < uv[0, 1]            # a point above the target is higher in the image
    assert abs(uv[1, 0] - K.cx) < 1e-6    # and not to the side: no roll
    R = cam.pose[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_look_at_straight_down_and_degenerate_input():
    cam = Camera.look_at([0, 0, 1.0], [0, 0, 0])
    np.testing.assert_allclose(cam.pose[:3, 2], [0, 0, -1], atol=1e-12)
    with pytest.raises(InvalidInputError, match="coincide"):
        Camera.look_at([0, 0, 0], [0, 0, 0])
    with pytest.raises(InvalidInputError, match="rigid"):
        Camera(Intrinsics.from_fov(), np.diag([1.0, 1, 2, 1]))


def test_mujoco_conversion_flips_y_and_z():
    cam = Camera.look_at([0.3, 0.2, 0.5], [0, 0, 0])
    pos, quat = cam.mujoco_pos_quat()
    R_mj = quat_to_mat(quat)
    np.testing.assert_allclose(pos, [0.3, 0.2, 0.5])
    np.testing.assert_allclose(R_mj[:, 0], cam.pose[:3, 0], atol=1e-9)     # x shared
    np.testing.assert_allclose(-R_mj[:, 2], cam.pose[:3, 2], atol=1e-9)    # MuJoCo looks along -z
    np.testing.assert_allclose(-R_mj[:, 1], cam.pose[:3, 1], atol=1e-9)    # and its y is up


def test_rotation_to_quat_matches_mujoco_on_all_branches():
    rng = np.random.default_rng(0)
    mats = [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]
    for _ in range(50):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        mats.append(q * np.sign(np.linalg.det(q)))
    for R in mats:
        q = rotation_to_quat(R)
        assert q[0] >= 0 and np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(quat_to_mat(q), R, atol=1e-9)


def test_random_views_lie_on_the_cap_and_repeat_for_a_seed():
    vr = ViewRange(distance=(0.4, 0.7), elevation=(math.radians(30), math.radians(60)), target_jitter=0.0)
    target = np.array([0.1, 0.0, 0.05])
    views = random_views(200, np.random.default_rng(3), target, view_range=vr)
    again = random_views(200, np.random.default_rng(3), target, view_range=vr)
    assert all(np.array_equal(a.pose, b.pose) for a, b in zip(views, again))
    offsets = np.array([v.position - target for v in views])
    dist = np.linalg.norm(offsets, axis=1)
    elev = np.arcsin(offsets[:, 2] / dist)
    assert dist.min() >= 0.4 - 1e-9 and dist.max() <= 0.7 + 1e-9
    assert elev.min() >= math.radians(30) - 1e-9 and elev.max() <= math.radians(60) + 1e-9
    az = np.arctan2(offsets[:, 1], offsets[:, 0])
    assert np.histogram(az, bins=4, range=(-math.pi, math.pi))[0].min() > 25   # all around
    for v in views[:10]:
        uv, _ = v.project(target)
        np.testing.assert_allclose(uv[0], [v.intrinsics.cx, v.intrinsics.cy], atol=1e-6)
    with pytest.raises(InvalidInputError):
        ViewRange(distance=(0.5, 0.2))


def test_default_view_frames_a_large_scene_and_round_trips():
    near = default_view([0, 0, 0], radius=0.05)
    far = default_view([0, 0, 0], radius=0.4)
    assert np.linalg.norm(far.position) > np.linalg.norm(near.position) >= 0.3 - 1e-9
    back = Camera.from_dict(json.loads(json.dumps(far.to_dict())))
    np.testing.assert_array_equal(back.pose, far.pose)
    assert back.intrinsics == far.intrinsics
    with pytest.raises(InvalidInputError, match="convention"):
        Camera.from_dict({**far.to_dict(), "convention": "opengl"})


def test_framing_view_keeps_every_point_in_the_central_fill_area():
    K = Intrinsics.from_fov(width=640, height=480)
    rng = np.random.default_rng(0)
    for _ in range(20):
        pts = rng.uniform(-1, 1, (8, 3)) * rng.uniform(0.02, 0.3, 3) + [0, 0, 0.1]
        cam = framing_view(pts, fill=0.7, intrinsics=K, elevation=rng.uniform(0.3, 1.4),
                           azimuth=rng.uniform(-np.pi, np.pi))
        uv, z = cam.project(pts)
        assert (z > 0).all()
        assert np.abs(uv[:, 0] - K.cx).max() <= 0.7 * K.width / 2 + 1e-6
        assert np.abs(uv[:, 1] - K.cy).max() <= 0.7 * K.height / 2 + 1e-6
        if np.linalg.norm(cam.position - 0.5 * (pts.min(0) + pts.max(0))) > 0.3 + 1e-9:
            # not held back by min_distance: the frame is tight on some side
            edge = max(np.abs(uv[:, 0] - K.cx).max() / (K.width / 2), np.abs(uv[:, 1] - K.cy).max() / (K.height / 2))
            assert edge == pytest.approx(0.7, abs=1e-6)
    small = framing_view([[0, 0, 0], [0.02, 0.02, 0.04]], intrinsics=K)
    assert np.linalg.norm(small.position - [0.01, 0.01, 0.02]) == pytest.approx(0.3)
    with pytest.raises(InvalidInputError, match="fill"):
        framing_view([[0, 0, 0]], fill=0.0)
