"""Convex decomposition: holes stay open, pieces are valid for MuJoCo, results are cached."""

import numpy as np
import pytest
import trimesh

from ovgrasp_studio.objects import collision
from ovgrasp_studio.objects.collision import convex_parts, is_solid_hull, points_in_hulls
from ovgrasp_studio.objects.library import load_object

# Panda fingertip pads are ~1.7-1.8 cm wide (menagerie hand.xml); test with a 2 cm square finger.
FINGER = 0.02


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("OVGRASP_CACHE", str(tmp_path))
    return tmp_path


def finger_through_hole(obj, n=9):
    """Points filling a 2 cm x 2 cm finger pushed along y through the handle hole."""
    cx, _, cz = obj.meta["anchors"]["handle_hole_center"]
    ys = np.linspace(-0.04, 0.04, 33)
    s = np.linspace(-FINGER / 2, FINGER / 2, n)
    grid = np.stack(np.meshgrid(s, ys, s, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid + np.array([cx, 0.0, cz])


def test_hull_validity_filter():
    cube = trimesh.creation.box((0.01, 0.01, 0.01))
    assert is_solid_hull(cube.vertices)
    assert not is_solid_hull(cube.vertices[:3])                       # < 4 vertices
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.5, 0]]) * 0.01
    assert not is_solid_hull(flat)                                     # coplanar
    assert not is_solid_hull(cube.vertices * 1e-3)                     # 10 um sliver


def test_points_in_hulls_is_exact_for_a_box():
    hull = trimesh.creation.box((0.02, 0.02, 0.02))
    inside = points_in_hulls([hull], np.array([[0, 0, 0], [0.0099, 0, 0], [0.0101, 0, 0]]))
    assert inside.tolist() == [True, True, False]


@pytest.mark.slow
def test_mug_handle_hole_admits_a_finger(cache):
    mug = load_object("mug/000")
    finger = finger_through_hole(mug)
    # Meaningful only because the single convex hull of the mug would block the finger.
    in_handle_plane = np.abs(finger[:, 1]) < 0.004
    assert points_in_hulls([mug.mesh.convex_hull], finger[in_handle_plane]).all()
    hulls = convex_parts(mug)
    assert len(hulls) >= 3
    assert not points_in_hulls(hulls, finger).any(), "a convex piece fills the handle hole"
    # The cup's inside stays empty too (the rim is graspable from inside).
    height = mug.mesh.bounds[1, 2]
    cx, cy, _ = mug.meta["anchors"]["rim_center"]
    inside_cup = np.array([[cx, cy, z] for z in np.linspace(0.03, height, 8)])
    assert not points_in_hulls(hulls, inside_cup).any()
    for hull in hulls:
        assert hull.is_watertight and is_solid_hull(hull.vertices)
    # The union of the pieces covers the mesh surface (no part lost).
    pts, _, _ = mug.sample_surface(500, seed=1)
    assert points_in_hulls(hulls, pts, margin=-0.002).mean() > 0.99

    # Cached: a second call reads the file and gives the same pieces.
    path = collision.cache_path(mug)
    assert path.exists() and path.parent == cache / "hulls"
    again = convex_parts(mug)
    assert len(again) == len(hulls)
    assert all(np.allclose(a.vertices, b.vertices) for a, b in zip(hulls, again))


def test_box_decomposes_to_few_pieces_and_cache_is_reused(cache, monkeypatch):
    box = load_object("box/000")
    hulls = convex_parts(box)
    assert 1 <= len(hulls) <= 4
    assert abs(sum(h.volume for h in hulls) - box.mesh.volume) < 0.05 * box.mesh.volume
    monkeypatch.setattr(collision, "_decompose", lambda obj: pytest.fail("cache was not used"))
    assert len(convex_parts(box)) == len(hulls)


def test_stale_or_corrupt_cache_is_rebuilt(cache):
    box = load_object("box/001")
    path = collision.cache_path(box)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"not an npz")
    hulls = convex_parts(box)
    assert hulls and path.stat().st_size > 100


@pytest.mark.slow
def test_a_decomposition_that_kills_its_process_is_retried_then_refused_never_fatal(box):
    from support import crashy

    from ovgrasp_studio.errors import OvgraspError

    pieces = collision._decompose(box, run=crashy.abort_when_preprocessing)   # we are still alive
    assert len(pieces) == 1 and pieces[0][0].shape == (4, 3)
    with pytest.raises(OvgraspError, match="crashed on box/000"):
        collision._decompose(box, run=crashy.always_abort)
