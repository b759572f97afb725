import numpy as np
import pytest

from ovgrasp_studio import gripper
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.lie.so3 import random_rotations
from ovgrasp_studio.ranking import RankingParams, build_cache, rank, rank_naive


def scene(seed=0, k=40, n=1500):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-0.05, 0.05, (n, 3)).astype(np.float32)
    rot = random_rotations(k, rng)
    poses = np.tile(np.eye(4), (k, 1, 1))
    poses[:, :3, :3] = rot
    poses[:, :3, 3] = rng.uniform(-0.04, 0.04, (k, 3)) - rot[:, :, 2] * gripper.TCP_Z
    # S(p) as fusion makes it: one value per view, -inf outside every view's mask
    per_view = np.array([0.2, 0.45, 0.6, 0.8, -np.inf])
    scores = per_view[rng.integers(0, len(per_view), n)]
    return points, poses.astype(np.float32), scores, rng.random(k)


@pytest.mark.parametrize("params", [
    RankingParams(), RankingParams(tau_s=0.3, w_sem=0.9), RankingParams(tau_s=0.7, delta=0.01, r_grip=0.03, w_sem=0.2),
    RankingParams(tau_s=0.45),  # exactly at a level: S > tau_s excludes the 0.45 points
])
def test_cached_ranking_equals_the_definition(params):
    points, poses, scores, geo = scene()
    cached = rank(build_cache(points, poses, scores), geo, params, scores)
    naive = rank_naive(points, poses, scores, geo, params)
    np.testing.assert_array_equal(cached.contact_count, naive.contact_count)
    np.testing.assert_allclose(cached.score_sem, naive.score_sem, atol=1e-12)
    np.testing.assert_array_equal(cached.order, naive.order)
    assert cached.target_size == naive.target_size
    assert cached.best == naive.best


def test_score_sem_by_hand():
    # One candidate whose pads sit on a line of points; the target is the half with x > 0.
    pose = np.eye(4, dtype=np.float32)
    pose[2, 3] = -gripper.TCP_Z                                    # TCP at the origin
    xs = np.linspace(-0.2, 0.2, 41)
    points = np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], 1).astype(np.float32)
    scores = np.where(xs > 0.0, 0.9, -np.inf)
    params = RankingParams(tau_s=0.5, delta=0.015, r_grip=0.05, w_sem=0.5)
    out = rank(build_cache(points, pose[None], scores), np.array([0.4]), params, scores)
    fingers = gripper.finger_surface_points(pose[None])[0]
    in_contact = np.linalg.norm(points[:, None] - fingers[None], axis=2).min(1) < 0.05
    near_target = np.array([np.abs(x - xs[xs > 0]).min() < 0.015 for x in xs])
    expected = (in_contact & near_target).sum() / in_contact.sum()
    assert out.score_sem[0] == pytest.approx(expected)
    assert 0 < expected < 1
    assert out.score_final[0] == pytest.approx(0.5 * expected + 0.5 * 0.4)


def test_weights_move_the_choice_between_safe_and_on_target():
    points, poses, scores, geo = scene(seed=3)
    cache = build_cache(points, poses, scores)
    sem = rank(cache, geo, RankingParams(w_sem=1.0), scores)
    geo_only = rank(cache, geo, RankingParams(w_sem=0.0), scores)
    assert sem.score_sem[sem.best] == sem.score_sem[sem.order].max()
    assert geo_only.score_geo[geo_only.best] == geo[geo_only.order].max()
    assert set(sem.order) == set(geo_only.order)   # the feasible set does not depend on w_sem


def test_discarded_candidates_and_grounding_failures_are_reported():
    points, poses, scores, geo = scene()
    cache = build_cache(points, poses, scores)
    empty = rank(cache, geo, RankingParams(tau_s=0.95), scores)
    assert empty.best is None and "P_target is empty" in empty.failure
    far = poses.copy()
    far[:, :3, 3] += 5.0                                          # every grasp far from the cloud
    none = rank(build_cache(points, far, scores), geo, RankingParams(), scores)
    assert none.best is None and "Score_sem > 0" in none.failure
    ok = rank(cache, geo, RankingParams(), scores)
    assert ok.failure is None
    assert all(ok.score_sem[i] > 0 for i in ok.order)
    table = ok.table()
    assert [r["idx"] for r in table[:len(ok.order)]] == list(ok.order)
    assert all(r["rank"] is None for r in table[len(ok.order):])


@pytest.mark.parametrize("bad", [dict(delta=0), dict(r_grip=0.5), dict(w_sem=1.2), dict(tau_s=float("nan"))])
def test_bad_params_are_refused(bad):
    with pytest.raises(InvalidInputError):
        RankingParams(**bad)


def test_w_geo_is_derived():
    assert RankingParams(w_sem=0.3).w_geo == pytest.approx(0.7)


def test_bad_inputs_are_refused():
    points, poses, scores, geo = scene()
    with pytest.raises(InvalidInputError):
        build_cache(points[:, :2], poses, scores)
    with pytest.raises(InvalidInputError):
        build_cache(points, poses, scores[:-1])
    with pytest.raises(InvalidInputError):
        rank(build_cache(points, poses, scores), geo[:-1], RankingParams())


def test_rank_without_the_semantic_filter_is_argmax_q_geo_over_eligible():
    """require_semantic=False (the geometry-only baseline) ranks every eligible candidate,
    also those with Score_sem = 0 and when P_target is empty; the default keeps Eq. (9)."""
    points, poses, scores, geo = scene(seed=5)
    cache = build_cache(points, poses, scores)
    eligible = np.ones(len(poses), bool)
    eligible[int(np.argmax(geo))] = False                         # the best one was dropped by the filter
    strict = RankingParams(tau_s=0.7, delta=0.002, r_grip=0.01, w_sem=0.0)   # some candidates get Score_sem = 0
    plain = rank(cache, geo, strict, scores, eligible=eligible, require_semantic=False)
    assert sorted(plain.order) == list(np.flatnonzero(eligible))
    assert plain.best == int(np.flatnonzero(eligible)[np.argmax(geo[eligible])]) and plain.failure is None
    default = rank(cache, geo, strict, scores, eligible=eligible)
    assert all(default.score_sem[i] > 0 for i in default.order) and len(default.order) < len(plain.order)
    empty = rank(cache, geo, RankingParams(w_sem=0.0, tau_s=0.95), scores, require_semantic=False)
    assert empty.best == int(np.argmax(geo)) and empty.failure is None
    none = rank(cache, geo, RankingParams(w_sem=0.0), scores, eligible=np.zeros(len(poses), bool),
                require_semantic=False)
    assert none.best is None and "no eligible candidate" in none.failure


def test_an_unknown_target_falls_back_to_q_geo_and_says_why():
    """rank_with_fallback: Eq. 9 while the scorer knows the phrase and P_target has points;
    otherwise Q_geo alone with mode and note, or (unknown_target="none") Eq. 9's empty answer."""
    from ovgrasp_studio.ranking import rank_with_fallback

    points, poses, scores, geo = scene(seed=6)
    cache = build_cache(points, poses, scores)
    known = rank_with_fallback(cache, geo, RankingParams(), scores)
    assert known.mode == "semantic" and known.note is None and known.best == rank(cache, geo, RankingParams(), scores).best
    empty = rank_with_fallback(cache, geo, RankingParams(tau_s=0.95), scores)
    assert empty.mode == "geometry_only" and "no_target" in empty.note and empty.best == int(np.argmax(geo))
    assert empty.params.tau_s == 0.95 and empty.params.w_sem == RankingParams().w_sem     # the user's knobs, as given
    unfamiliar = rank_with_fallback(cache, geo, RankingParams(), scores, familiar=False)
    assert unfamiliar.mode == "geometry_only" and "unfamiliar" in unfamiliar.note
    assert unfamiliar.best == int(np.argmax(geo)) and (unfamiliar.score_sem == known.score_sem).all()
    none = rank_with_fallback(cache, geo, RankingParams(tau_s=0.95), scores, unknown_target="none")
    assert none.best is None and none.mode == "semantic" and "P_target is empty" in none.failure
    with pytest.raises(InvalidInputError):
        rank_with_fallback(cache, geo, RankingParams(), scores, unknown_target="guess")


def test_sessions_before_the_fallback_keep_eq9_alone():
    from ovgrasp_studio.pipeline.params import PipelineParams

    assert PipelineParams().unknown_target == "geometry"
    assert PipelineParams.from_dict({}, version=3).unknown_target == "none"
    assert PipelineParams.from_dict({"unknown_target": "geometry"}, version=3).unknown_target == "geometry"
