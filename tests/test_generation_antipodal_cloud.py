"""The antipodal baseline generator on synthetic partial clouds (no model, no simulation)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import trimesh

from ovgrasp_studio import gripper
from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.generation.antipodal_cloud import AntipodalCloudConfig, sample_antipodal

RADIUS, HEIGHT = 0.025, 0.10          # a can standing on the table (z = 0): 5 cm across, fits the hand
CAMERA = np.array([0.45, 0.0, 0.30])  # a 3/4 view from above, as the pipeline's observation
CFG = AntipodalCloudConfig()


def partial_cloud(mesh: trimesh.Trimesh, n: int = 6000, seed: int = 0, noise: float = 0.0005) -> np.ndarray:
    """The surface a camera at CAMERA sees (faces turned towards it; the far side removed), with sensor-like noise."""
    points, faces = trimesh.sample.sample_surface_even(mesh, n, seed=seed)
    seen = (mesh.face_normals[faces] * (CAMERA - points)).sum(axis=1) > 0
    rng = np.random.default_rng(seed)
    return (points[seen] + rng.normal(0.0, noise, (int(seen.sum()), 3))).astype(np.float32)


def can_mesh() -> trimesh.Trimesh:
    can = trimesh.creation.cylinder(radius=RADIUS, height=HEIGHT, sections=64)
    can.apply_translation([0.0, 0.0, HEIGHT / 2])
    return can


@pytest.fixture(scope="module")
def can_cloud():
    return partial_cloud(can_mesh())


@pytest.fixture(scope="module")
def can_grasps(can_cloud):
    return sample_antipodal(can_cloud, num_candidates=60, seed=0, table_z=0.0, camera=CAMERA)


def _radial_normal(points: np.ndarray) -> np.ndarray:
    """The can's true outward normal on its side wall."""
    n = np.asarray(points, np.float64).copy()
    n[:, 2] = 0.0
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_it_returns_k_world_poses_in_the_hand_convention(can_grasps):
    r = can_grasps
    assert r.poses.shape == (60, 4, 4) and r.poses.dtype == np.float32
    assert r.kept.shape == r.penetration.shape == r.width.shape == (60,) and r.contacts.shape == (60, 2, 3)
    rot = r.poses[:, :3, :3].astype(np.float64)
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-5)
    assert np.allclose(np.linalg.det(rot), 1.0, atol=1e-5)
    assert r.kept.sum() >= 30, r.stats                        # the can's silhouette holds plenty of pairs
    assert r.kept[: r.kept.sum()].all()                       # collision-free ones come first
    assert r.timings_s["total"] < 2.0


def test_the_fingers_close_across_near_antipodal_contacts_of_the_can(can_grasps):
    r = can_grasps
    p1, p2 = r.contacts[:, 0].astype(np.float64), r.contacts[:, 1].astype(np.float64)
    side = (np.abs(p1[:, 2] - HEIGHT) > 0.004) & (np.abs(p2[:, 2] - HEIGHT) > 0.004)   # off the lid's rim
    assert side.mean() > 0.9
    axis = (p2 - p1) / np.linalg.norm(p2 - p1, axis=1, keepdims=True)
    cone = math.cos(math.atan(CFG.mu)) - 0.1                  # noisy estimated normals vs the true ones
    assert ((-_radial_normal(p1[side]) * axis[side]).sum(1) >= cone).all()
    assert ((_radial_normal(p2[side]) * axis[side]).sum(1) >= cone).all()
    assert (r.width <= CFG.max_contact_width + 1e-6).all() and (r.width >= CFG.min_width).all()
    assert np.median(r.width[side]) == pytest.approx(2 * RADIUS, abs=0.006)   # across the diameter
    # the hand's +y is the closing axis, and the TCP sits on the contacts' midpoint (+ depth along z)
    poses = r.poses.astype(np.float64)
    assert ((poses[:, :3, 1] * axis).sum(1) > 0.999).all()
    offset = gripper.tcp_positions(poses) - 0.5 * (p1 + p2)
    assert np.abs((offset * poses[:, :3, 1]).sum(1)).max() < 1e-4 and np.linalg.norm(offset, axis=1).max() < 0.015


def test_no_kept_hand_reaches_below_the_fitted_table(can_grasps, can_cloud):
    low = gripper.lowest_z(can_grasps.poses, gripper.MAX_WIDTH)
    assert (low[can_grasps.kept] >= CFG.table_clearance - 1e-5).all()
    raised = sample_antipodal(can_cloud, num_candidates=60, seed=0, table_z=0.03, camera=CAMERA)
    assert raised.stats["below_table"] > can_grasps.stats["below_table"]   # a higher table rejects more
    assert (gripper.lowest_z(raised.poses[raised.kept], gripper.MAX_WIDTH) >= 0.03).all()


def test_hands_approach_from_the_cameras_side(can_grasps):
    poses = can_grasps.poses.astype(np.float64)
    mid = can_grasps.contacts.astype(np.float64).mean(axis=1)
    assert ((poses[:, :3, 2] * (mid - CAMERA)).sum(1) >= -1e-6).all()


def test_the_collision_check_rejects_hands_that_hold_observed_points(can_cloud):
    # a box of points beside the can, on the camera's side: many approaches run through it
    wall = trimesh.creation.box(extents=(0.02, 0.12, 0.12))
    wall.apply_translation([0.06, 0.0, 0.06])
    cloud = np.concatenate([can_cloud, partial_cloud(wall, 3000, seed=1)])
    r = sample_antipodal(cloud, num_candidates=60, seed=0, table_z=0.0, camera=CAMERA)
    independent = np.asarray(gripper.points_in_hand(r.poses.astype(np.float64), cloud.astype(np.float64)))
    np.testing.assert_array_equal(r.penetration, independent)       # the fast count is the plain one
    assert (independent[r.kept] == 0).all()
    assert r.stats["collisions"] > 0 and (~r.kept).any() and (independent[~r.kept & r.clears_table] > 0).all()
    # a kept pose pushed 4 cm deeper along its approach drives the palm into the can: no longer free
    pose = r.poses[np.flatnonzero(r.kept)[0]].astype(np.float64).copy()
    pose[:3, 3] += 0.04 * pose[:3, 2]
    assert gripper.points_in_hand(pose[None], cloud.astype(np.float64))[0] > 0


def test_same_seed_same_candidates_other_seed_others(can_cloud, can_grasps):
    again = sample_antipodal(can_cloud, num_candidates=60, seed=0, table_z=0.0, camera=CAMERA)
    np.testing.assert_array_equal(again.poses, can_grasps.poses)
    np.testing.assert_array_equal(again.kept, can_grasps.kept)
    other = sample_antipodal(can_cloud, num_candidates=60, seed=1, table_z=0.0, camera=CAMERA)
    assert not np.array_equal(other.poses, can_grasps.poses)


def test_without_a_camera_normals_point_away_from_the_centroid(can_cloud):
    r = sample_antipodal(can_cloud, num_candidates=20, seed=0, table_z=0.0, camera=None)
    assert len(r.poses) == 20 and r.kept.any()


def test_few_pairs_give_more_approaches_each_and_then_fewer_candidates():
    r = sample_antipodal(partial_cloud(can_mesh(), 1500), num_candidates=400, seed=0, table_z=0.0, camera=CAMERA,
                         config=replace(CFG, rays=256))
    assert 0 < r.stats["pairs"] * r.stats["approaches_per_pair"] < 400, r.stats
    assert r.stats["approaches_per_pair"] > CFG.approaches_per_pair
    assert len(r.poses) == r.stats["poses"] < 400 and 0 < r.kept.sum() == r.stats["collision_free"]


def test_one_flat_face_has_no_pair_and_says_so():
    plate = trimesh.creation.box(extents=(0.1, 0.1, 0.002))
    top = partial_cloud(plate, 3000)
    top = top[top[:, 2] > 0]                                  # the top face alone: nothing opposite it seen
    with pytest.raises(OvgraspError, match="no antipodal contact pair") as err:
        sample_antipodal(top, num_candidates=10, seed=0, camera=CAMERA)
    assert err.value.hint


@pytest.mark.parametrize("cloud, match", [
    (np.zeros((0, 3)), "empty"),
    (np.array([[0.0, 0.0, np.nan]] * 100), "NaN"),
    (np.zeros((100, 2)), "shape"),
])
def test_bad_clouds_are_refused_with_a_hint(cloud, match):
    with pytest.raises(InvalidInputError, match=match) as err:
        sample_antipodal(cloud, num_candidates=10)
    assert err.value.hint


def test_bad_arguments_are_refused(can_cloud):
    for kwargs in ({"num_candidates": 0}, {"num_candidates": 2.5}, {"seed": -1}, {"camera": (0.0, 1.0)},
                   {"camera": (0.0, np.inf, 1.0)}, {"table_z": float("nan")}, {"table_z": "0.0"},
                   {"config": {"mu": 0.5}}):
        with pytest.raises(InvalidInputError):
            sample_antipodal(can_cloud, **({"num_candidates": 10} | kwargs))
    for bad in ({"mu": 0.0}, {"min_width": 0.2}, {"depth_range": (-0.02, 0.0)}, {"ray_radius": 0.01}, {"rays": 0}):
        with pytest.raises(InvalidInputError):
            AntipodalCloudConfig(**bad)
