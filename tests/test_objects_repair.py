"""Mesh repair: planar holes are capped and pieces unioned; labels survive; ragged holes are refused."""

import numpy as np
import trimesh

from ovgrasp_studio.objects.repair import close_and_union


def test_open_box_is_capped_with_neighbouring_labels():
    box = trimesh.creation.box((0.04, 0.04, 0.04))
    top = np.flatnonzero(np.isclose(box.triangles_center[:, 2], 0.02))
    keep = np.setdiff1d(np.arange(len(box.faces)), top)
    open_box = box.submesh([keep], append=True)
    labels = np.where(open_box.triangles_center[:, 0] > 0.019, 1, 0).astype(np.int32)   # +x side is part 1
    result = close_and_union(open_box, labels)
    assert result is not None and result.capped_holes == 1 and result.pieces == 1
    assert result.mesh.is_watertight
    assert abs(result.mesh.volume - 0.04 ** 3) < 1e-9
    plus_x = result.mesh.triangles_center[:, 0] > 0.019
    assert (result.face_part[plus_x] == 1).all()


def test_overlapping_closed_pieces_are_unioned():
    a = trimesh.creation.box((0.04, 0.04, 0.04))
    b = trimesh.creation.box((0.04, 0.04, 0.04))
    b.apply_translation([0.02, 0, 0])
    both = trimesh.util.concatenate([a, b])
    labels = np.r_[np.zeros(12, np.int32), np.ones(12, np.int32)]
    result = close_and_union(both, labels)
    assert result.mesh.is_watertight and abs(result.mesh.volume - 0.06 * 0.04 * 0.04) < 1e-9
    assert set(np.unique(result.face_part)) == {0, 1}


def test_ragged_hole_is_left_alone():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    # Remove a band-shaped, non-planar patch: faces whose centroid is near the x-z plane on one side.
    c = sphere.triangles_center
    cut = np.flatnonzero((np.abs(c[:, 1]) < 0.008) & (c[:, 0] > 0))
    holed = sphere.submesh([np.setdiff1d(np.arange(len(sphere.faces)), cut)], append=True)
    assert close_and_union(holed, np.zeros(len(holed.faces), np.int32)) is None


def test_nearest_face_labels_points_like_the_surface():
    from ovgrasp_studio.objects.labeling import nearest_face
    from ovgrasp_studio.objects.library import load_object
    mug = load_object("mug/004")
    points, _, parts = mug.sample_surface(300, seed=3)
    assert (mug.face_part[nearest_face(mug.mesh, points)] == parts).mean() > 0.98
