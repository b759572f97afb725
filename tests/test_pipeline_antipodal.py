"""A whole run with the antipodal baseline generator (--generator antipodal): the later stages, a
resume, the recording, a re-rank, the what-if engine, the report and the tuning panel accept
a session whose candidates have no denoising steps. Sizes as tests/test_pipeline_real.py's."""

from __future__ import annotations

import numpy as np
import pytest

from ovgrasp_studio.pipeline.files import StageFiles
from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.pipeline.run import rerank, resume, run_pipeline
from ovgrasp_studio.pipeline.source import Source
from ovgrasp_studio.recording import record_result
from ovgrasp_studio.session import SessionStore

pytestmark = pytest.mark.slow
K = 16
SMALL = PipelineParams(candidates=K, steps=5, n_views=3, view_size=192, record_rollouts=2, seed=1,
                       generator="antipodal")
NO_STEPS = "no denoising steps: antipodal generator"


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return tmp_path_factory.mktemp("antipodal-sessions")


@pytest.fixture(scope="module")
def run(store):
    return record_result(run_pipeline(Source.library("mug/003"), "grasp the mug by its handle", SMALL,
                                      store_root=store, progress=False), store_root=store, progress=False)


def test_the_run_is_ranked_and_judged_from_antipodal_candidates(run, store):
    assert run["candidates"] == K and run["ranked"] >= 1 and run["failure"] is None
    assert run["best"] is not None and isinstance(run["best"]["outcome"]["success"], bool)
    assert run["timings_ms"]["encode"] is not None and run["timings_ms"]["generate"] is not None
    with SessionStore(store).open(run["session"]) as s:
        assert s.status == "complete" and all(r["status"] == "complete" for r in s.manifest["stages"].values())
        assert s.manifest["params"]["generator"] == "antipodal" and s.manifest["params_version"] == PipelineParams.SCHEMA_VERSION
        summary = s.manifest["stages"]["generate"]["summary"]
        assert summary["generator"] == "antipodal" and summary["unused"] == ["steps", "sampler", "temperature"]
        files = StageFiles(s)
        assert files.generator() == "antipodal" and not files.has_denoising_steps()
        traj = files.trajectory()
        assert "trajectory" not in traj and traj["kept"].shape == (K,) and traj["contacts"].shape == (K, 2, 3)
        assert len(files.outcomes()) == K and files.q_geo().shape == (K,)
        best = run["best"]["index"]
        assert files.kept()[best]                         # the ranking picks among the collision-free ones


def test_a_resume_finds_every_stage_current(run, store):
    out = resume(run["session"], store_root=store, progress=False)
    with SessionStore(store).open(out["session"]) as s:
        assert set(s.manifest["last_run"]["stages"].values()) == {"cached"}


def test_the_recording_shows_the_candidates_and_says_there_are_no_steps(run, store):
    from rerun.chunk import RrdReader

    from ovgrasp_studio.recording.data import SessionData
    from ovgrasp_studio.recording.log_info import summary_markdown

    rec = RrdReader(run["recording"]).stream().collect()
    paths = {line.split(" rows=")[0] for line in str(rec.summary()).splitlines()}
    assert {"/world/generation/candidates", "/world/grasps/ranked", "/plots/generation"} <= paths
    assert not any(p.startswith("/plots/noise") or p.startswith("/plots/norms") for p in paths)
    with SessionStore(store).open(run["session"]) as s:
        text = summary_markdown(SessionData(s))
    assert "unused: antipodal generator" in text.replace("\\", "")


def test_rerank_what_if_report_and_panel_accept_the_session(run, store, tmp_path):
    from ovgrasp_studio.notebook import SessionPanel
    from ovgrasp_studio.pipeline.live import LiveSession
    from ovgrasp_studio.pipeline.whatif import BatchEngine
    from ovgrasp_studio.ranking import RankingParams
    from ovgrasp_studio.report import write_report

    out = rerank(run["session"], variant="geometry", store_root=store, w_sem=0.0)
    assert out["variant"] == "geometry" and out["candidates"] == K
    result = BatchEngine.from_live([LiveSession.load(run["session"], store)]).evaluate(RankingParams(tau_s=0.25))
    assert result.metrics.n == 1
    html = write_report([run["session"]], tmp_path / "r.html", store_root=store).read_text()
    assert run["session"] in html
    panel = SessionPanel.open(run["session"], store, viewer=False)
    assert panel.stepper is None and NO_STEPS in panel.no_steps.value
    panel.sliders.w_sem.value = 0.0
    assert panel.ranking.params.w_sem == 0.0 and np.isfinite(panel.last_update_ms)
