"""Fusion (Eq. 3–4) against hand computations on synthetic views, statuses, and corrections."""

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.fusion import (CORRECTED_SCORE, USER_MASK, FusionInputs, GroundingError, apply_correction,
                                             fuse, fuse_views, lift_mask, remove_corrections)
from ovgrasp_studio.grounding.views import render_views


@pytest.fixture(scope="module")
def plane():
    """A 20 × 20 grid of points 1 cm apart on z = 0, seen by two cameras high above it."""
    g = np.stack(np.meshgrid(np.arange(20), np.arange(20), indexing="ij"), -1).reshape(-1, 2) * 0.01
    points = np.c_[g - g.mean(0), np.zeros(len(g))]
    colors = np.full((len(points), 3), 200, np.uint8)
    views = render_views(points, colors, n_views=2, image_size=96, elevation=np.deg2rad(80))
    return points, views


def pixel_mask(view, points, sel) -> np.ndarray:
    """The mask of exactly the pixels the selected points project to."""
    uv, _, ok = view.project(points[sel])
    assert ok.all()
    m = np.zeros(view.index.shape, bool)
    px = np.rint(uv).astype(int)
    m[px[:, 1], px[:, 0]] = True
    return m


def own_points(view, points, mask) -> np.ndarray:
    """Indices of the points whose pixel is inside mask (the definition of Eq. 3, by hand)."""
    uv, _, ok = view.project(points)
    px = np.rint(uv).astype(int)
    return np.flatnonzero(ok & mask[np.clip(px[:, 1], 0, mask.shape[0] - 1), np.clip(px[:, 0], 0, mask.shape[1] - 1)])


def test_two_view_fusion_matches_hand_computation(plane):
    points, views = plane
    a = np.arange(0, 60)          # in view 0's best mask and view 1's best mask
    b = np.arange(60, 120)        # only in view 0's best mask
    c = np.arange(200, 260)       # only in view 1's best mask
    d = np.arange(300, 340)       # in view 0's losing mask
    m00 = pixel_mask(views[0], points, np.r_[a, b])
    m01 = pixel_mask(views[0], points, d)
    m10 = pixel_mask(views[1], points, np.r_[a, c])
    in00, in10 = own_points(views[0], points, m00), own_points(views[1], points, m10)
    res = fuse_views(points, views, [np.stack([m01, m00]), m10[None]], [np.array([0.3, 0.6]), np.array([0.4])],
                     tau_s=0.5, lift="project")
    assert res.chosen.tolist() == [1, 0]                          # m_v* = argmax_k s_{v,k}
    np.testing.assert_allclose(res.view_scores, [0.6, 0.4])
    expected = np.full(len(points), -np.inf)
    expected[in10] = 0.4
    expected[in00] = 0.6                                          # S(p) = max over the views holding p
    np.testing.assert_allclose(res.point_score, expected)
    assert set(np.flatnonzero(res.target)) == set(in00)           # Eq. 4 with tau_s = 0.5
    assert set(np.r_[a, b]) <= set(in00) and not set(d) & set(np.flatnonzero(res.target))
    assert (res.source_view[in00] == 0).all() and (res.source_mask[in00] == 1).all()
    only_c = np.setdiff1d(in10, in00)
    assert len(only_c) and (res.source_view[only_c] == 1).all()
    assert res.view_status == ("ok", "below_tau")
    assert res.ok and res.reason is None
    lower = res.with_tau(0.35)                                    # re-threshold only
    assert set(np.flatnonzero(lower.target)) == set(in00) | set(in10)
    assert lower.view_status == ("ok", "ok")
    info = res.explain(int(only_c[0]))
    assert info["view"] == 1 and info["score"] == pytest.approx(0.4) and info["target"] is False


def test_tau_above_every_score_is_a_reported_failure(plane):
    points, views = plane
    m = pixel_mask(views[0], points, np.arange(50))
    res = fuse_views(points, views, [m[None], m[None] & False | pixel_mask(views[1], points, np.arange(50))[None]],
                     [np.array([0.31]), np.array([0.42])], tau_s=0.9)
    assert res.status == "failed" and res.n_target == 0
    assert "tau_s" in res.reason and "0.420" in res.reason and "view 1" in res.reason
    assert res.view_status == ("below_tau", "below_tau")
    with pytest.raises(GroundingError, match="grounding failed") as err:
        res.raise_if_failed()
    assert "tau_s" in err.value.hint


def test_views_without_masks(plane):
    points, views = plane
    empty = np.zeros((0, *views[0].index.shape), bool)
    res = fuse_views(points, views, [empty, empty], [np.zeros(0), np.zeros(0)], tau_s=0.1)
    assert res.status == "failed" and "no view has a mask" in res.reason
    assert res.view_status == ("no_masks", "no_masks") and np.isnan(res.view_scores).all()
    m = pixel_mask(views[1], points, np.arange(30))
    res = fuse_views(points, views, [empty, m[None]], [np.zeros(0), np.array([0.5])], tau_s=0.1)
    assert res.ok and res.view_status == ("no_masks", "ok") and res.chosen.tolist() == [-1, 0]
    off = np.zeros_like(m)
    off[0, 0] = True                                              # a mask on no point of the cloud
    res = fuse_views(points, views, [empty, off[None]], [np.zeros(0), np.array([0.5])], tau_s=0.1)
    assert res.status == "failed" and "no points" in res.reason and res.view_status[1] == "empty_mask"


def test_visible_lift_drops_occluded_points():
    """A small plate 5 cm above a big one: the plate's mask covers back points only with 'project'."""
    g = np.stack(np.meshgrid(np.arange(24), np.arange(24), indexing="ij"), -1).reshape(-1, 2) * 0.01
    back = np.c_[g - g.mean(0), np.zeros(len(g))]
    h = np.stack(np.meshgrid(np.arange(6), np.arange(6), indexing="ij"), -1).reshape(-1, 2) * 0.01
    front = np.c_[h - h.mean(0), np.full(len(h), 0.05)]
    points = np.r_[back, front]
    colors = np.full((len(points), 3), 180, np.uint8)
    view = render_views(points, colors, n_views=1, image_size=128, elevation=np.pi / 2 - 1e-3)[0]
    plate = np.isin(view.index, np.arange(len(back), len(points)))
    inputs = FusionInputs(points=points, views=(view,), masks=(plate[None],), scores=(np.array([0.7]),))
    proj, vis = lift_mask(inputs, 0, plate, "project"), lift_mask(inputs, 0, plate, "visible")
    assert vis[len(back):].all() and proj[len(back):].all()
    hidden = np.flatnonzero((np.abs(back[:, :2]) < 0.015).all(axis=1))     # well inside the plate's shadow
    assert len(hidden) >= 9
    assert proj[hidden].all()                                # 'project' counts the points behind the plate
    assert not vis[hidden].any()                             # 'visible' does not
    assert fuse(inputs, 0.5, "visible").n_target < fuse(inputs, 0.5, "project").n_target


def test_correction_replaces_one_view_mask_and_changes_target(plane):
    points, views = plane
    m_wrong = pixel_mask(views[0], points, np.arange(0, 80))
    m_right = pixel_mask(views[0], points, np.arange(200, 280))
    m1 = pixel_mask(views[1], points, np.arange(0, 80))
    res = fuse_views(points, views, [np.stack([m_wrong, m_right]), m1[None]], [np.array([0.6, 0.5]), np.array([0.3])],
                     tau_s=0.4, lift="project")
    before = set(np.flatnonzero(res.target))
    right_pts = set(own_points(views[0], points, m_right))
    assert not before & right_pts

    picked = apply_correction(res, 0, sam_mask_id=1, reason="the handle is mask 1")
    assert picked.chosen[0] == 1 and picked.corrected.tolist() == [True, False]
    assert picked.view_scores[0] == CORRECTED_SCORE
    assert set(np.flatnonzero(picked.target)) == right_pts        # view 1 stays under tau_s
    assert picked.corrections[0]["kind"] == "sam_mask" and picked.corrections[0]["reason"] == "the handle is mask 1"
    assert res.chosen[0] == 0                                     # the original result is untouched

    drawn = pixel_mask(views[1], points, np.arange(340, 400))
    both = apply_correction(picked, 1, mask=drawn, score=0.45)    # chains on the corrected inputs
    assert both.chosen.tolist() == [1, USER_MASK]
    assert set(np.flatnonzero(both.target)) == right_pts | set(own_points(views[1], points, drawn))
    assert len(both.corrections) == 2

    def disk_segmenter(view, positive, negative):                 # any (view, pos, neg) -> mask callable
        yy, xx = np.mgrid[:view.index.shape[0], :view.index.shape[1]]
        x, y = positive[0]
        return (xx - x) ** 2 + (yy - y) ** 2 <= 36

    uv, _, _ = views[1].project(points[390:391])
    clicked = apply_correction(res, 1, positive=uv, segment=disk_segmenter)
    assert clicked.corrections[0]["kind"] == "points" and clicked.target[390]
    undone = remove_corrections(both)
    assert np.array_equal(undone.target, res.target)


def test_bad_inputs_are_reported(plane):
    points, views = plane
    m = pixel_mask(views[0], points, np.arange(10))[None]
    with pytest.raises(InvalidInputError, match="1 masks but 2 scores"):
        fuse_views(points, views, [m, m], [np.array([0.1, 0.2]), np.array([0.1])], tau_s=0.1)
    with pytest.raises(InvalidInputError, match="one mask set"):
        fuse_views(points, views, [m], [np.array([0.1])], tau_s=0.1)
    res = fuse_views(points, views, [m, m], [np.array([0.5]), np.array([0.5])], tau_s=0.1)
    with pytest.raises(InvalidInputError, match="no mask 3"):
        apply_correction(res, 0, sam_mask_id=3)
    with pytest.raises(InvalidInputError, match="exactly one"):
        apply_correction(res, 0)
    with pytest.raises(InvalidInputError, match="out of range"):
        apply_correction(res, 5, sam_mask_id=0)
    with pytest.raises(InvalidInputError, match="must be"):
        apply_correction(res, 0, mask=np.zeros((3, 3), bool))
    with pytest.raises(InvalidInputError, match="lift"):
        fuse(res.inputs, 0.1, lift="xray")


def test_round_trip_arrays(plane):
    points, views = plane
    m = pixel_mask(views[0], points, np.arange(40))
    res = fuse_views(points, views, [np.stack([m, m]), m[None]], [np.array([0.2, 0.5]), np.array([0.1])], tau_s=0.15)
    a = res.to_arrays()
    off = a["mask_score_offsets"]
    np.testing.assert_allclose(a["mask_scores"][off[0]:off[1]], [0.2, 0.5])
    rec = res.to_record()
    assert rec["status"] == "ok" and rec["chosen"] == [1, 0] and rec["view_status"][1] == "below_tau"


def test_a_view_marked_not_visible_is_left_out_of_fusion(plane):
    points, views = plane
    a, b = np.arange(0, 60), np.arange(200, 260)
    m0, m1 = pixel_mask(views[0], points, a), pixel_mask(views[1], points, b)
    res = fuse_views(points, views, [m0[None], m1[None]], [np.array([0.6]), np.array([0.7])], tau_s=0.5, lift="project")
    hidden = apply_correction(res, 1, not_visible=True, reason="view 1 cannot see the part")
    assert hidden.ok and hidden.view_status == ("ok", "not_visible") and hidden.corrected.tolist() == [False, True]
    assert hidden.chosen[1] == -1 and np.isnan(hidden.view_scores[1]) and not hidden.members[1].any()
    assert (hidden.source_view != 1).all()                     # view 1 gives no point its S(p)
    assert set(np.flatnonzero(hidden.target)) == set(own_points(views[0], points, m0))
    assert hidden.corrections[-1]["kind"] == "not_visible" and hidden.corrections[-1]["score"] is None
    both = apply_correction(hidden, 0, not_visible=True)
    assert both.status == "failed" and "every view (2) was marked as not seeing the part" in both.reason
    with pytest.raises(InvalidInputError, match="exactly one of"):
        apply_correction(res, 0, mask=m0, not_visible=True)
    assert remove_corrections(hidden).view_status == res.view_status      # undoing the mark restores view 1
