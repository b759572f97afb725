"""The studio's what-if engine agrees with pipeline.live exactly, and bad sessions give clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from support.studio import copy_session

from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.pipeline.sessions import complete_session_ids, open_live, open_many
from ovgrasp_studio.pipeline.whatif import BatchEngine, SessionEngine, metrics_from
from ovgrasp_studio.pipeline.live import BatchMetrics, LiveSession, batch_whatif
from ovgrasp_studio.ranking import RankingParams


def random_params(rng, levels) -> RankingParams:
    taus = np.concatenate([levels, levels - 1e-3, [levels.min() - 0.1, levels.max() + 0.1]])
    r_grip = float(rng.uniform(0.005, 0.1))
    r_grip = round(r_grip, 3) if rng.random() < 0.7 else r_grip           # mostly on the slider's 1 mm grid
    return RankingParams(tau_s=float(rng.choice(taus)), delta=float(rng.uniform(0.001, 0.08)),
                         r_grip=r_grip, w_sem=float(rng.choice([0.0, 1.0, rng.uniform()])))


def test_batch_engine_picks_the_same_grasp_and_metrics_as_live_ranking(studio_store):
    root, ids = studio_store
    lives = [LiveSession.load(sid, root) for sid in ids.values()]
    engine = BatchEngine.from_live(lives)
    rng = np.random.default_rng(0)
    levels = np.concatenate([e.cache.levels for e in engine.engines])
    for _ in range(60):
        params = random_params(rng, levels)
        result = engine.evaluate(params)
        metrics, verdicts = batch_whatif(lives, **params.to_dict())
        assert [v["best"] for v in result.verdicts] == [v["best"] for v in verdicts]
        assert [v["failure_type"] for v in result.verdicts] == [v["failure_type"] for v in verdicts]
        assert result.metrics.to_dict() == metrics.to_dict()


def test_the_curve_over_w_sem_is_batch_whatif_at_each_w_sem(studio_store):
    root, ids = studio_store
    lives = [LiveSession.load(sid, root) for sid in ids.values()]
    engine = BatchEngine.from_live(lives, curve_w_sem=(0.0, 0.3, 0.7, 1.0))
    result = engine.evaluate(RankingParams(tau_s=0.25, delta=0.01, r_grip=0.03, w_sem=0.5))
    for point in result.curve:
        metrics, _ = batch_whatif(lives, tau_s=0.25, delta=0.01, r_grip=0.03, w_sem=point.w_sem)
        assert (point.gsr, point.sar, point.hmean) == pytest.approx((metrics.gsr, metrics.sar, metrics.hmean))


def test_the_grid_contact_set_is_the_exact_one(studio_store):
    from ovgrasp_studio.pipeline.whatif import grid_index

    root, ids = studio_store
    engine = SessionEngine(LiveSession.load(ids["success"], root))
    d = engine.cache.contact_dist
    for r in (0.005, 0.02, 0.05, 0.073, 0.1):
        i = grid_index(r)
        assert i is not None and ((engine.grid_levels <= i) == (d < r)).all()
    assert grid_index(0.0505) is None and grid_index(np.float64(0.05)) is None


def test_metrics_follow_the_papers_definitions():
    success = np.array([True, True, True, False])
    semantic = np.array([True, False, True, True])        # the 4th is not held: it cannot count for SAR
    gsr, sar, hmean = metrics_from(success, semantic)
    assert (gsr, sar) == (0.75, pytest.approx(2 / 3))
    assert hmean == pytest.approx(2 * 0.75 * (2 / 3) / (0.75 + 2 / 3))
    verdicts = [{"success": s, "semantic_ok": m, "failure_type": "x"} for s, m in zip(success, semantic)]
    assert BatchMetrics.from_verdicts(verdicts).sar == pytest.approx(sar)


def test_an_empty_target_falls_back_to_q_geo_or_without_the_fallback_is_a_grounding_miss(studio_store):
    root, ids = studio_store
    lives = [LiveSession.load(sid, root) for sid in ids.values()]
    engine = BatchEngine.from_live(lives)
    result = engine.evaluate(RankingParams(tau_s=5.0))
    assert [v["best"] for v in result.verdicts] == [live.rank(tau_s=5.0).best for live in lives]
    assert all(live.rank(tau_s=5.0).mode == "geometry_only" for live in lives)
    for e in engine.engines:
        e.fallback = False                        # a session run with --unknown-target none
    engine._curve_key = None
    result = engine.evaluate(RankingParams(tau_s=5.0))
    assert {v["failure_type"] for v in result.verdicts} == {"grounding_miss"}
    assert result.metrics.gsr == 0.0 and all(p.gsr == 0.0 for p in result.curve)


def test_level_taus_cover_every_distinct_target_set(studio_store):
    root, ids = studio_store
    engine = SessionEngine(LiveSession.load(ids["success"], root))
    sizes = {int(np.count_nonzero(engine.point_scores > t)) for t in engine.level_taus()}
    assert len(sizes) == len(engine.cache.levels) + 1 and 0 in sizes


def test_missing_corrupt_and_running_sessions_say_what_is_wrong(studio_store, tmp_path):
    shared, ids = studio_store
    root = tmp_path
    copy_session(shared, ids["success"], ids["success"], dest_root=root)
    with pytest.raises(OvgraspError, match="no session 'nope'"):
        open_live("nope", root)
    with pytest.raises(OvgraspError, match="invalid session id"):
        open_live("../etc", root)
    broken = copy_session(root, ids["success"], ids["success"] + "-corrupt", dest_root=root)
    (root / broken / "session.json").write_text("{not json")
    with pytest.raises(OvgraspError, match="corrupt"):
        open_live(broken, root)
    running = copy_session(root, ids["success"], ids["success"] + "-running", dest_root=root)
    manifest = json.loads((root / running / "session.json").read_text())
    manifest["status"] = "running"
    (root / running / "session.json").write_text(json.dumps(manifest))
    with pytest.raises(OvgraspError, match="interrupted, not complete"):
        open_live(running, root)
    bad_stage = copy_session(root, ids["success"], ids["success"] + "-badstage", dest_root=root)
    (root / bad_stage / "stages/assess/q_geo.npy").write_bytes(b"garbage")
    with pytest.raises(OvgraspError, match="corrupt"):
        open_live(bad_stage, root)
    loaded, problems = open_many([ids["success"], "nope", broken], root)
    assert [s.id for s in loaded] == [ids["success"]]
    assert [p.session for p in problems] == ["nope", broken] and "hint" not in problems[0].message
    assert set(complete_session_ids(root)) == {ids["success"], bad_stage}   # not the corrupt or running ones
