"""Failure-case reports: self-contained, escaped, summarised by failure type and category."""

from __future__ import annotations

import base64
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from support.studio import copy_session

from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.report import collect_cases, write_report
from ovgrasp_studio.report.cases import resolve_targets
from ovgrasp_studio.report.render3d import render_grasps
from ovgrasp_studio.ranking import RankingParams

EVIL = 'grasp the <script>alert("x")</script> mug & its $handle$ by the "handle"'


def _evil(path):
    manifest = json.loads((path / "session.json").read_text())
    manifest["inputs"]["instruction"] = EVIL
    (path / "session.json").write_text(json.dumps(manifest))


def images_of(html: str) -> list[np.ndarray]:
    return [np.asarray(Image.open(io.BytesIO(base64.b64decode(b)))) for b in
            re.findall(r'src="data:image/png;base64,([^"]+)"', html)]


def test_report_is_self_contained_escaped_and_summarised(studio_store, tmp_path):
    root, ids = studio_store
    evil = copy_session(root, ids["geometric"], "evil-copy", _evil, dest_root=tmp_path)
    for sid in ids.values():
        copy_session(root, sid, sid, dest_root=tmp_path)
    out = write_report(list(ids.values()) + [evil, "missing-one"], tmp_path / "r.html", store_root=tmp_path, pdf=True)
    html = out.read_text()
    assert "<script" not in html and "&lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt;" in html
    assert not re.search(r'(src|href)="(https?:)?//', html), "the report links outside itself"
    summary = html.split("<h3>Cases</h3>")[0]
    assert re.search(r"geometric_miss</span></td><td>2</td><td>2</td>", summary)    # 2 mugs
    assert re.search(r"semantic_miss</span></td><td>1</td>", summary) and re.search(r"success</span></td><td>1</td>", summary)
    assert "missing-one: no session" in html                   # left out, listed, not fatal
    assert html.count('<h2 id="case-') == 4
    pictures = images_of(html)
    assert len(pictures) >= 4 * (2 + 1 + 2)                     # per case: 2 views, P_target, 2 renders
    assert all(p.std() > 5 for p in pictures), "a blank picture in the report"
    pdf = (tmp_path / "r.pdf").read_bytes()
    assert pdf.startswith(b"%PDF") and pdf.count(b"/Type /Page") >= 5


def test_failures_only_and_what_if_parameters(studio_store, tmp_path):
    root, ids = studio_store
    cases, problems = collect_cases(list(ids.values()), store_root=root, failures_only=True)
    assert sorted(c.failure_type for c in cases) == ["geometric_miss", "semantic_miss"] and problems == []
    empty, _ = collect_cases(list(ids.values()), store_root=root, params=RankingParams(tau_s=9.0))
    assert all(c.ranking.mode == "geometry_only" for c in empty)      # P_target empty: Q_geo alone, said
    out = write_report([ids["success"]], tmp_path / "g.html", store_root=root, params=RankingParams(tau_s=9.0))
    html = out.read_text()
    assert "tau_s = 9" in html and "ranked by Q_geo alone" in html and "no_target" in html


def test_run_files_name_their_sessions(studio_store, tmp_path):
    root, ids = studio_store
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"sessions": [ids["success"], {"session": ids["semantic"]}]}))
    assert resolve_targets(run) == [ids["success"], ids["semantic"]]
    (tmp_path / "bad.json").write_text(json.dumps({"trials": []}))
    with pytest.raises(InvalidInputError, match="no 'sessions' list"):
        resolve_targets(tmp_path / "bad.json")
    with pytest.raises(InvalidInputError, match="invalid session id"):
        resolve_targets("../no-such-folder/x")


def test_a_report_of_nothing_openable_is_an_error(studio_store, tmp_path):
    root, ids = studio_store
    with pytest.raises(OvgraspError, match="none of the 2 session"):
        write_report(["nope", "gone"], tmp_path / "x.html", store_root=root)
    with pytest.raises(InvalidInputError, match="should end in .html"):
        write_report([ids["success"]], tmp_path / "x.pdf", store_root=root)
    assert list(tmp_path.iterdir()) == []


def test_grasp_render_shows_the_hands_and_the_target_part(studio_store):
    from ovgrasp_studio.pipeline.sessions import open_live
    from ovgrasp_studio.recording import colors
    from ovgrasp_studio.report.cases import Case

    root, ids = studio_store
    case = Case.load(open_live(ids["success"], root))
    obj = case.object_model()
    with_hands = render_grasps(obj, case.object_pose(), case.poses()[case.top], "handle", size=(200, 150))
    angles = [(90.0, -20.0)]
    bare = render_grasps(obj, case.object_pose(), case.poses()[case.top][:0], "handle", size=(200, 150), angles=angles)
    hands = render_grasps(obj, case.object_pose(), case.poses()[case.top], "handle", size=(200, 150), angles=angles)
    assert len(with_hands) == 2 and with_hands[0].shape == (150, 200, 3)
    assert np.abs(hands[0].astype(int) - bare[0].astype(int)).max(axis=-1).mean() > 3      # the hands show
    orange = (np.abs(bare[0].astype(int) - np.array(colors.TARGET_PART)).max(axis=-1) < 60).sum()
    assert orange > 20, "the asked-for part is not tinted"


def test_report_command_writes_html_and_pdf_for_failures(studio_store, tmp_path):
    import subprocess
    import sys

    root, ids = studio_store
    out = tmp_path / "cli" / "failures.html"
    proc = subprocess.run([sys.executable, "-m", "ovgrasp_studio.cli", "report", *ids.values(), "--failures",
                           "--pdf", "-o", str(out), "--store", str(root), "--json"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)
    assert payload["report"] == str(out.resolve()) and out.read_text().count('<h2 id="case-') == 2
    assert Path(payload["pdf"]).read_bytes()[:5] == b"%PDF-"
    bad = subprocess.run([sys.executable, "-m", "ovgrasp_studio.cli", "report", "no-such-session", "-o",
                          str(tmp_path / "x.html"), "--store", str(root)], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "error:" in bad.stderr and "hint:" in bad.stderr
    assert not (tmp_path / "x.html").exists()
