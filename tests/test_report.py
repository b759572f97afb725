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

    def orange(im):
        return int((np.abs(im.astype(int) - np.array(colors.TARGET_PART)).max(axis=-1) < 60).sum())

    assert orange(bare[0]) > 20, "the asked-for part is not tinted"
    from ovgrasp_studio.report.render3d import side_views

    fixed = render_grasps(obj, case.object_pose(), case.poses()[case.top], "handle", size=(200, 150),
                          angles=[side_views(case.poses()[case.top])[0]])
    assert orange(with_hands[0]) >= orange(fixed[0]), "the default angle shows less of the asked part"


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


A4_WIDTH_IN = 8.27


def pdf_font_sizes(data: bytes) -> list[float]:
    """Every text size set in the PDF's content streams (the "/F1 8 Tf" operators matplotlib writes)."""
    import zlib

    sizes = []
    for m in re.finditer(rb"stream\r?\n(.*?)\r?\nendstream", data, re.S):
        try:
            content = zlib.decompress(m.group(1))
        except zlib.error:
            continue                                               # an image or a font, not a page
        sizes += [float(x) for x in re.findall(rb"/F\d+ ([\d.]+) Tf", content)]
    return sizes


def pdf_words(pdf: Path) -> tuple[list[tuple[float, float]], list[tuple]]:
    """(page sizes in pt, [(page, x0, y0, x1, y1, word)]) from poppler's pdftotext -bbox."""
    import html as html_lib
    import subprocess

    out = subprocess.run(["pdftotext", "-bbox", str(pdf), "-"], capture_output=True, text=True, check=True).stdout
    sizes, words = [], []
    for page in re.finditer(r'<page width="([\d.]+)" height="([\d.]+)">(.*?)</page>', out, re.S):
        sizes.append((float(page[1]), float(page[2])))
        for w in re.finditer(r'<word xMin="([\d.]+)" yMin="([\d.]+)" xMax="([\d.]+)" yMax="([\d.]+)">(.*?)</word>',
                             page[3]):
            words.append((len(sizes) - 1, *map(float, w.groups()[:4]), html_lib.unescape(w[5])))
    return sizes, words


@pytest.mark.skipif(__import__("shutil").which("pdftoppm") is None,
                    reason="needs poppler's pdftoppm and pdftotext: apt-get install poppler-utils")
def test_pdf_pages_render_legible_unclipped_and_none_empty(studio_store, tmp_path):
    """Each page rendered to PNG (pdftoppm) holds ink; every word lies inside the margins, at 7.5 pt
    or more, on no other word; every caption is there whole; the corrections say before → after."""
    import subprocess

    from ovgrasp_studio.notebook.mask_editor import MaskEditor
    from ovgrasp_studio.report.build import case_figures

    root, ids = studio_store
    sid = copy_session(root, ids["semantic"], "pdf-copy", dest_root=tmp_path)
    for other in (ids["success"], ids["geometric"]):
        copy_session(root, other, other, dest_root=tmp_path)
    editor = MaskEditor.open(sid, 0, tmp_path)
    editor.toggle_mask(int(np.argmax(editor.edit.sam_masks.sum(axis=(1, 2)))))
    if editor.edit.needs_confirmation:
        editor.keep_mask()
    record = editor.apply("the whole mug, to see what it changes")
    assert record is not None, editor.message.value
    targets = [ids["success"], ids["geometric"], sid]
    out = write_report(targets, tmp_path / "r.html", store_root=tmp_path, pdf=True)
    html = out.read_text()
    corrections = html.split("Corrections by hand")[1]
    assert "the whole mug, to see what it changes" in corrections
    assert "held, off the asked part (handle)" in corrections and "semantic_miss" in corrections   # before
    pdf = out.with_suffix(".pdf")
    subprocess.run(["pdftoppm", "-r", "30", "-png", str(pdf), str(tmp_path / "page")], check=True)
    pages = sorted(tmp_path.glob("page-*.png"))
    sizes, words = pdf_words(pdf)
    assert len(pages) == len(sizes) >= 3
    for path in pages:
        ink = (np.asarray(Image.open(path).convert("L")) < 240).mean()
        assert ink > 0.03, f"{path.name} is (nearly) empty: {ink:.1%} ink"
    margin = 0.3 * 72                    # the layout keeps 0.6 in; poppler boxes a word by its font's full height
    for page, x0, y0, x1, y1, word in words:
        width, height = sizes[int(page)]
        assert margin <= x0 and x1 <= width - margin and margin <= y0 and y1 <= height - margin, (page, word)
    for p in range(len(sizes)):                # no word over another: compare the middle band of each box
        b = np.array([w[1:5] for w in words if w[0] == p])
        mid, half = (b[:, 1] + b[:, 3]) / 2, (b[:, 3] - b[:, 1]) * 0.12
        x0, x1, y0, y1 = b[:, 0] + 0.3, b[:, 2] - 0.3, mid - half, mid + half
        overlap = ((x0[:, None] < x1[None]) & (x0[None] < x1[:, None])
                   & (y0[:, None] < y1[None]) & (y0[None] < y1[:, None]))
        np.fill_diagonal(overlap, False)
        assert not overlap.any(), f"words overlap on page {p + 1}"
    sizes_pt = pdf_font_sizes(pdf.read_bytes())
    assert sizes_pt and min(sizes_pt) >= 8, f"type below 8 pt: {sorted(set(sizes_pt))}"
    from ovgrasp_studio.report import pdf as layout

    cell_pt = ((A4_WIDTH_IN - 2 * layout.MARGIN - layout.GAP) / layout.PER_ROW["rollouts"]) * 72
    assert 12 * cell_pt / 360 >= 8, "the rollout plots' 12 px labels print below 8 pt"
    text = "".join(w[5] for w in words)
    cases, _ = collect_cases(targets, store_root=tmp_path)
    for case in cases:
        for kind, figs in case_figures(case).items():
            for _image, caption in ([] if kind == "notes" else figs):
                assert "".join(caption.split()) in text, f"caption cut: {caption!r}"
    assert "".join("the whole mug, to see what it changes".split()) in text
