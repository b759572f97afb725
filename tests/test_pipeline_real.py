"""The whole pipeline with the shipped models, no stand-ins: `demo` as a user types it, a small
real run, its re-rank, its recording, the tuning panel on it, and a sensor cloud without
ground truth. Sizes are small (K = 16, T = 5, 3 views) except the demo itself."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.pipeline.run import rerank, run_pipeline
from ovgrasp_studio.pipeline.source import Source
from ovgrasp_studio.recording import record_result
from ovgrasp_studio.session import SessionStore

pytestmark = pytest.mark.slow
K, T = 16, 5
SMALL = PipelineParams(candidates=K, steps=T, n_views=3, view_size=192, record_rollouts=2, seed=1)
TIMINGS = ("parse", "render", "segment", "score", "fuse", "encode", "generate", "assess", "rank", "simulate", "total")


def read_rrd(path):
    from rerun.chunk import RrdReader

    return RrdReader(path).stream().collect()


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return tmp_path_factory.mktemp("real-sessions")


@pytest.fixture(scope="module")
def small(store):
    return record_result(run_pipeline(Source.library("mug/003"), "grasp the mug by its handle", SMALL,
                                      store_root=store, progress=False), store_root=store, progress=False)


def test_demo_json_reports_the_top_grasp_its_outcome_and_the_recording(tmp_path):
    env = os.environ | {"OVGRASP_SESSIONS": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-m", "ovgrasp_studio.cli", "demo", "--json"], env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout)
    assert out["target"] == out["target"] | {"object": "mug", "part": "handle"}
    assert out["candidates"] == 100 and "missing_weights" not in out
    best = out["best"]
    assert np.asarray(best["pose"]).shape == (4, 4)
    assert 0.0 < best["score_sem"] <= 1.0 and 0.0 <= best["score_geo"] <= 1.0
    w = PipelineParams().w_sem
    assert best["score_final"] == pytest.approx(w * best["score_sem"] + (1 - w) * best["score_geo"], abs=1e-6)
    assert isinstance(best["outcome"]["success"], bool) and best["outcome"]["reason"]
    assert set(TIMINGS) <= set(out["timings_ms"]) and all(out["timings_ms"][k] is not None for k in TIMINGS)
    t = out["timings_ms"]                      # a cold process: loading and imports reported apart
    assert t["load"] > 0 and t["import"] > 0 and t["record"] > 0
    assert t["wall"] >= t["import"] + t["total"]
    rrd = out["recording"]
    assert rrd and os.path.getsize(rrd) < 20e6
    assert SessionStore(tmp_path).open(out["session"]).status == "complete"


def test_a_small_real_run_stores_every_stage(small, store):
    with SessionStore(store).open(small["session"]) as s:
        assert s.status == "complete"
        assert all(rec["status"] == "complete" for rec in s.manifest["stages"].values())
        traj = s.load_npz("generate", "trajectory")
        assert traj["trajectory"].shape == (T + 1, K, 4, 4) and traj["sigma_r"].shape == (T + 1,)
        rot = traj["trajectory"][..., :3, :3]
        np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-4)
        q = s.load_array("assess", "q_geo")
        assert q.shape == (K,) and ((q >= 0) & (q <= 1)).all()
        outcomes = s.load_json("simulate", "outcomes")
        assert len(outcomes) == K and all(isinstance(o["success"], bool) for o in outcomes)
        scores = s.load_table("score", "scores")
        assert len(scores["score"]) >= 3 and np.isfinite(scores["score"]).all()
    assert small["candidates"] == K and small["target"]["part"] == "handle"
    assert small["best"] is None or small["best"]["outcome"]["reason"]


def test_rerank_of_the_real_run_is_a_variant_and_reuses_the_outcomes(small, store, monkeypatch):
    import ovgrasp_studio.simulation.batch as batch

    monkeypatch.setattr(batch, "run_trials", lambda *a, **k: pytest.fail("re-ranking must not simulate"))
    out = rerank(small["session"], variant="geometry", store_root=store, w_sem=0.0)
    assert out["variant"] == "geometry" and out["params"]["w_sem"] == 0.0
    if out["best"] is not None:
        assert out["best"]["score_final"] == pytest.approx(out["best"]["score_geo"], abs=1e-6)
    with SessionStore(store).open(small["session"]) as s:
        assert "geometry" in s.manifest["variants"]
        assert s.load_json("rank", "best")["params"]["w_sem"] == PipelineParams().w_sem   # the original is untouched


def test_the_recording_of_the_real_run_has_the_trajectory_and_candidates(small):
    rec = read_rrd(small["recording"])
    paths = {line.split(" rows=")[0] for line in str(rec.summary()).splitlines()}
    assert {"/world/cloud", "/world/generation/candidates", "/world/grasps/ranked", "/tables/ranking",
            "/world/grounding/target"} <= paths
    df = rec.reader(index="denoise_step", contents="/world/generation/candidates").to_pandas()
    col = "/world/generation/candidates:LineStrips3D:strips"
    assert sorted(df[df[col].notna()]["denoise_step"].astype(int)) == list(range(T + 1))


def test_the_tuning_panel_reranks_the_real_session(small, store):
    from ovgrasp_studio.notebook import SessionPanel

    panel = SessionPanel.open(small["session"], store, viewer=False)
    before = panel.ranking_html.value
    panel.sliders.w_sem.value = 0.0
    panel.sliders.delta.value = 0.04
    assert panel.ranking.params.w_sem == 0.0 and panel.ranking.params.delta == pytest.approx(0.04)
    assert panel.ranking_html.value != before and panel.last_update_ms < 1000


def test_a_sensor_cloud_runs_without_simulation_or_ground_truth(small, store, tmp_path):
    with SessionStore(store).open(small["session"]) as s:
        points = s.load_array("segment_scene", "points")
    from ovgrasp_studio.perception.cloud import PointCloud
    from ovgrasp_studio.perception.io import write_ply

    ply = tmp_path / "scan.ply"
    write_ply(ply, PointCloud(points=points))
    out = run_pipeline(Source.points(ply), "grasp the mug by its handle", SMALL, store_root=store, progress=False)
    assert out["simulated"] is False and out["ground_truth"] is False
    assert out["best"] is None or out["best"]["outcome"] is None
    with SessionStore(store).open(out["session"]) as s:
        assert s.manifest["stages"]["simulate"]["status"] == "skipped"
