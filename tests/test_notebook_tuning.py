"""The tuning panel: moving a slider from the kernel re-ranks, re-judges and redraws at once."""

from __future__ import annotations

import os
import re

import ipywidgets as W
import numpy as np
import pytest

from support.studio import copy_session
from support.synthetic import PARAMS

from ovgrasp_studio.notebook import BatchPanel, SessionPanel, tuning_panel
from ovgrasp_studio.pipeline.live import LiveSession
from ovgrasp_studio.session import SessionStore


def top_candidate(html: str) -> int:
    """The candidate in the first row of the ranked-grasp table."""
    first_row = html.split("<tbody>")[1].split("</tr>")[0]
    return int(re.findall(r"<td[^>]*>([^<]*)</td>", first_row)[1])


def test_moving_w_sem_reranks_and_shows_the_new_best_grasp(studio_store):
    root, ids = studio_store
    panel = SessionPanel.open(ids["success"], root, viewer=False)
    live = LiveSession.load(ids["success"], root)
    seen = []
    for w_sem in (0.0, 1.0):
        panel.sliders.w_sem.value = w_sem
        expected = live.rank(w_sem=w_sem)
        assert panel.verdict["best"] == expected.best == top_candidate(panel.ranking_html.value)
        assert f"candidate {expected.best}" in panel.verdict_html.value
        assert "w_geo = " + f"{1 - w_sem:.2f}" in panel.sliders.w_geo.value
        seen.append(panel.ranking_html.value)
    assert seen[0] != seen[1], "the ranking table did not change with w_sem"
    assert panel.last_update_ms is not None and "updated in" in panel.timing.value


def test_each_slider_reaches_the_ranking(studio_store):
    root, ids = studio_store
    panel = SessionPanel.open(ids["success"], root, viewer=False)
    live = LiveSession.load(ids["success"], root)
    panel.sliders.r_grip.value = 0.02
    panel.sliders.delta.value = 0.005
    expected = live.rank(r_grip=0.02, delta=0.005)
    assert panel.ranking.params.r_grip == pytest.approx(0.02) and panel.ranking.params.delta == pytest.approx(0.005)
    assert (panel.ranking.score_sem == expected.score_sem).all()
    panel.sliders.tau_s.value = panel.sliders.tau_s.max          # above every S(p): P_target is empty
    assert panel.ranking.mode == "geometry_only" and "no_target" in panel.ranking_html.value   # Q_geo alone, said
    assert panel.verdict["best"] == int(np.argmax(np.where(live.files.kept(), live.files.q_geo(), -np.inf)))
    assert "ranked by Q_geo alone" in panel.ranking_html.value


def test_the_cached_outcome_is_shown_without_simulating(studio_store, monkeypatch):
    import ovgrasp_studio.simulation as simulation

    root, ids = studio_store
    monkeypatch.setattr(simulation, "run_trial", lambda *a, **k: pytest.fail("the panel simulated"))
    monkeypatch.setattr(simulation, "run_trials", lambda *a, **k: pytest.fail("the panel simulated"))
    panel = SessionPanel.open(ids["geometric"], root, viewer=False)
    assert panel.verdict["failure_type"] == "geometric_miss"
    assert "slipped_during_lift" in panel.verdict_html.value and "not held" in panel.verdict_html.value


def test_bad_sessions_show_a_message_not_a_traceback(studio_store, tmp_path):
    root, ids = studio_store
    missing = SessionPanel.open("20260101-000000-gone-000000", root, viewer=False)
    assert isinstance(missing, W.HTML) and "no session" in missing.value and "ovgrasp-error" in missing.value
    running = copy_session(root, ids["success"], "running-copy", dest_root=tmp_path)
    store = SessionStore(tmp_path)
    session = store.open(running, write=True)           # a live writer holds it
    session.manifest["status"] = "running"
    session.save_manifest()
    try:
        panel = tuning_panel(running, tmp_path, viewer=False)
        assert isinstance(panel, W.HTML) and "is running, not complete" in panel.value
        assert "--resume" in panel.value
    finally:
        session.close()
    assert isinstance(BatchPanel.open(["nope", "gone"], root, viewer=False), W.HTML)


def test_batch_panel_reports_gsr_sar_hmean_and_the_curve(studio_store):
    root, ids = studio_store
    panel = tuning_panel(list(ids.values()) + ["nope"], root, viewer=False)
    assert isinstance(panel, BatchPanel)
    # success + geometric miss (not held) + semantic miss (held by the body): GSR 2/3, SAR 1/2
    assert "GSR 66.7% · SAR 50.0% · H-Mean 57.1%" in panel.metrics_html.value
    assert "1 session(s) left out" in panel.message.value and "nope" in panel.message.value
    svg = panel.curve_html.value
    assert svg.count("<circle") == len(panel.engine.curve_w_sem) + 1 and 'class="ovgrasp-marker"' in svg
    assert panel.table_html.value.count("<tr>") == 1 + 3
    curve_before = [(p.gsr, p.sar) for p in panel.result.curve]
    panel.sliders.w_sem.value = 0.9                     # the curve is over w_sem: only the marker moves
    assert [(p.gsr, p.sar) for p in panel.result.curve] == curve_before
    panel.sliders.tau_s.value = panel.sliders.tau_s.max    # P_target empty everywhere: Q_geo alone (the fallback)
    for verdict in panel.result.verdicts:
        files = LiveSession.load(verdict["session"], root).files
        assert verdict["best"] == int(np.argmax(np.where(files.kept(), files.q_geo(), -np.inf)))


def test_save_as_variant_stores_the_ranking_beside_the_original(studio_store, tmp_path):
    root, ids = studio_store
    sid = copy_session(root, ids["success"], "variant-copy", dest_root=tmp_path)
    panel = SessionPanel.open(sid, tmp_path, viewer=False)
    panel.sliders.w_sem.value = 0.9
    record = panel.save_variant("w09")
    assert record["variant"] == "w09" and "saved as variant" in panel.message.value
    with SessionStore(tmp_path).open(sid) as s:
        assert s.manifest["variants"]["w09"]["params"]["w_sem"] == pytest.approx(0.9)
        assert s.load_json("rank", "best")["params"]["w_sem"] == pytest.approx(PARAMS.w_sem)    # the original stays


@pytest.mark.slow
def test_the_embedded_viewer_follows_g_star_and_the_denoise_step(studio_store, monkeypatch):
    monkeypatch.setenv("RERUN_NOTEBOOK_ASSET", os.environ.get("RERUN_NOTEBOOK_ASSET", "serve-local"))
    root, ids = studio_store
    panel = SessionPanel.open(ids["success"], root, viewer=True)
    assert panel.viewer is not None, panel.message.value
    steps = []
    monkeypatch.setattr(panel.viewer.viewer, "set_time_ctrl", lambda **kw: steps.append(kw))
    sent = []
    original = panel.viewer.show_choice
    monkeypatch.setattr(panel.viewer, "show_choice", lambda pose, label="": sent.append(original(pose, label)))
    panel.sliders.w_sem.value = 0.0
    panel.sliders.w_sem.value = 1.0
    panel.sliders.delta.value = 0.021               # same g*: nothing is re-sent
    assert sent[:2] == [True, True] and sent[2] is False
    panel.stepper.slider.value = 0
    assert steps[-1] == {"timeline": "denoise_step", "sequence": 0}
    assert "prior sample" in panel.stepper.readout.value
    assert panel.viewer.widget in panel.widget.children


def test_a_held_grasp_shows_how_far_its_contacts_are_from_the_part(studio_store):
    root, ids = studio_store
    panel = SessionPanel.open(ids["semantic"], root, viewer=False)
    far = panel.verdict["contact_dist_m"]
    assert panel.verdict["success"] and min(far) > 0.02          # held by the body, far from the part
    assert "semantic_miss" in panel.verdict_html.value
    assert f"{far[0] * 100:.1f} / {far[1] * 100:.1f} cm from the" in panel.verdict_html.value
