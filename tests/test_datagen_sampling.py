"""Antipodal candidates, the table and collision checks, and perturbations (no simulation)."""

import math

import numpy as np
import pytest
import trimesh

from ovgrasp_studio import gripper
from ovgrasp_studio.datagen import feasibility
from ovgrasp_studio.datagen.antipodal import AntipodalConfig, perpendicular_basis, sample_antipodal, sample_in_cone
from ovgrasp_studio.datagen.negatives import PerturbConfig, perturb_poses, perturbed_candidates
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.library import load_object


@pytest.fixture(scope="module")
def box_candidates(box):
    return sample_antipodal(box, 1500, np.random.default_rng(0))


def _normals_at(obj, points):
    _, _, tri = trimesh.proximity.closest_point(obj.mesh, np.asarray(points, np.float64))
    return obj.mesh.face_normals[tri]


def _open_hand_corners_z(poses):
    """Lowest world z of the open hand, straight from gripper.hand_boxes (independent of feasibility.py)."""
    lows = []
    for pose in np.asarray(poses, np.float64):
        z = []
        for b in gripper.hand_boxes(gripper.MAX_WIDTH):
            for s in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
                z.append((pose[:3, :3] @ (b.center + s * b.half_extents) + pose[:3, 3])[2])
        lows.append(min(z))
    return np.array(lows)


def test_box_candidates_are_antipodal_within_the_cone_and_width(box, box_candidates):
    cfg = AntipodalConfig()
    c = box_candidates
    assert len(c) >= 20, c.stats
    p1, p2 = c.contacts[:, 0].astype(np.float64), c.contacts[:, 1].astype(np.float64)
    axis = (p2 - p1) / np.linalg.norm(p2 - p1, axis=1, keepdims=True)
    n1, n2 = _normals_at(box, p1), _normals_at(box, p2)
    cos_cone = math.cos(math.atan(cfg.mu))
    assert ((-n1 * axis).sum(1) >= cos_cone - 1e-4).all()      # p1: axis enters along the inward normal
    assert ((n2 * axis).sum(1) >= cos_cone - 1e-4).all()       # p2: axis leaves along the outward normal
    assert ((n1 * n2).sum(1) <= -math.cos(2 * math.atan(cfg.mu)) + 1e-4).all()   # normals roughly opposite
    width = np.linalg.norm(p2 - p1, axis=1)
    assert (width < gripper.MAX_WIDTH - cfg.width_margin).all() and (width > cfg.min_width).all()
    # a box's antipodal widths are its three dimensions (those that fit the hand)
    dims = box.mesh.extents
    assert np.min(np.abs(width[:, None] - dims[None]), axis=1).max() < 0.025


def test_candidate_poses_put_the_fingers_across_the_contacts(box_candidates):
    cfg = AntipodalConfig()
    poses = box_candidates.poses.astype(np.float64)
    rot = poses[:, :3, :3]
    assert np.allclose(np.einsum("kji,kjl->kil", rot, rot), np.eye(3), atol=1e-5)
    assert np.allclose(np.linalg.det(rot), 1.0, atol=1e-5)
    p1, p2 = box_candidates.contacts[:, 0], box_candidates.contacts[:, 1]
    axis = (p2 - p1) / np.linalg.norm(p2 - p1, axis=1, keepdims=True)
    assert np.allclose((rot[:, :, 1] * axis).sum(1), 1.0, atol=1e-5)        # hand y = finger axis
    # TCP = contact midpoint moved along the approach by the depth offset (or a table retraction)
    offset = gripper.tcp_positions(poses) - 0.5 * (p1 + p2)
    depth = (offset * rot[:, :, 2]).sum(1)
    assert np.allclose(offset, depth[:, None] * rot[:, :, 2], atol=1e-5)
    assert depth.min() >= -cfg.max_retract - 1e-6 and depth.max() <= cfg.depth_range[1] + 1e-6


def test_no_candidate_reaches_below_the_table(box_candidates):
    low = _open_hand_corners_z(box_candidates.poses)
    assert (low >= AntipodalConfig().table_clearance - 1e-6).all()
    assert np.allclose(low, feasibility.lowest_hand_z(box_candidates.poses), atol=1e-6)


def test_flat_object_gets_candidates_only_by_retracting_above_the_table():
    knife = load_object("knife/000")
    cands = sample_antipodal(knife, 3000, np.random.default_rng(1))
    assert cands.stats["below_table"] > 0.9 * cands.stats["poses"]     # most orientations dig into the table
    assert len(cands) > 0
    assert (_open_hand_corners_z(cands.poses) >= 0).all()
    # fingers straddle the object: something lies between the open pads
    pts, _, _ = knife.sample_surface(4000, seed=0)
    assert feasibility.closes_on_object(cands.poses, pts).all()


def test_candidates_do_not_overlap_the_mesh(box):
    checked, _, _ = box.sample_surface(4000, seed=9)
    cands = sample_antipodal(box, 800, np.random.default_rng(4), surface_points=checked)
    assert len(cands) > 0 and cands.stats["collisions"] > 0
    assert (np.asarray(gripper.points_in_hand(cands.poses, checked, width=gripper.MAX_WIDTH)) == 0).all()
    # a denser sample may graze a box edge between the checked points, but only by about their spacing
    dense, _, _ = box.sample_surface(30000, seed=5)
    local = gripper.to_hand_frame(cands.poses[:40], dense)                  # (K, N, 3)
    deepest = 0.0
    for b in gripper.hand_boxes(gripper.MAX_WIDTH):
        depth = (b.half_extents - np.abs(local - b.center)).min(-1)         # > 0 inside the box
        deepest = max(deepest, float(depth.max()))
    assert deepest < 0.003


def test_fast_hand_count_matches_gripper(box):
    rng = np.random.default_rng(3)
    pts, _, _ = box.sample_surface(3000, seed=1)
    cands = sample_antipodal(box, 200, rng, AntipodalConfig(collision_samples=100))
    poses = np.concatenate([cands.poses, perturb_poses(cands.poses, rng).astype(np.float32)])
    fast = feasibility.count_points_in_open_hand(poses, pts, chunk=7)
    slow = gripper.points_in_hand(poses, pts, width=gripper.MAX_WIDTH)
    assert np.array_equal(fast, np.asarray(slow)) and fast.max() > 0


def test_cone_samples_stay_inside_the_cone():
    rng = np.random.default_rng(0)
    axes = rng.normal(size=(5000, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    d = sample_in_cone(axes, 0.4, rng)
    cos = (d * axes).sum(1)
    assert np.allclose(np.linalg.norm(d, axis=1), 1) and cos.min() >= math.cos(0.4) - 1e-9
    assert np.mean(cos < math.cos(0.3)) > 0.3        # fills the cone, not just its axis
    u, v = perpendicular_basis(axes)
    assert np.allclose(np.cross(u, v), axes, atol=1e-9)


def test_perturbations_have_the_asked_size_about_the_tcp(box_candidates):
    rng = np.random.default_rng(2)
    cfg = PerturbConfig()
    base = np.repeat(box_candidates.poses[:5].astype(np.float64), 200, axis=0)
    out = perturb_poses(base, rng, cfg)
    shift = np.linalg.norm(gripper.tcp_positions(out) - gripper.tcp_positions(base), axis=1)
    rel = np.einsum("kji,kjl->kil", base[:, :3, :3], out[:, :3, :3])
    angle = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert shift.min() >= cfg.translation[0] - 1e-9 and shift.max() <= cfg.translation[1] + 1e-9
    assert angle.min() >= cfg.rotation[0] - 1e-6 and angle.max() <= cfg.rotation[1] + 1e-6
    poses, source = perturbed_candidates(box_candidates.poses[:10], rng, cfg)
    assert len(poses) == len(source) <= 10 * cfg.per_positive and len(poses) > 0
    assert feasibility.clears_table(poses, cfg.table_clearance).all()


def test_bad_sampler_settings_are_refused(box):
    with pytest.raises(InvalidInputError):
        AntipodalConfig(mu=0)
    with pytest.raises(InvalidInputError):
        AntipodalConfig(depth_range=(-0.02, 0.0))      # the contact would leave the pad
    with pytest.raises(InvalidInputError):
        PerturbConfig(translation=(0.03, 0.01))
    with pytest.raises(InvalidInputError):
        sample_antipodal(box, 0, np.random.default_rng(0))
    with pytest.raises(InvalidInputError):
        sample_antipodal("box/000", 10, np.random.default_rng(0))
