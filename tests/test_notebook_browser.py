"""The session browser: a sample grid over the store's index (filters that combine, sorting,
paging, thumbnails, multi-select into the mask editor and a report, state kept for a reload)."""

from __future__ import annotations

import base64
import io
import json

import ipywidgets as W
import numpy as np
import pytest
from PIL import Image

from support.studio import link_session

from ovgrasp_studio.notebook.browser import ALL, AS_RUN, FAILURES, FailureBrowser
from ovgrasp_studio.session import SessionStore


@pytest.fixture
def store(studio_store, tmp_path):
    """The three studio sessions, linked into a store of this test's own (the browser writes its
    thumbnails and state there)."""
    root, ids = studio_store
    dest = tmp_path / "sessions"
    dest.mkdir()
    for sid in ids.values():
        link_session(root, sid, sid, dest)
    SessionStore(dest).rebuild_index()
    return dest, ids


def png(b64: str) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(b64))).convert("RGB"))


def test_browser_lists_failures_with_thumbnails_and_opens_a_case(store):
    root, ids = store
    browser = FailureBrowser.open(list(ids.values()), root)
    assert browser.type_filter.value == FAILURES
    assert sorted(r["failure_type"] for r in browser.shown) == ["geometric_miss", "semantic_miss"]
    assert "<b>2</b> of 3 sessions match" in browser.count.value
    for row in browser.grid.rows:                          # g* close-up and best view, both drawn
        for kind in ("closeup", "view"):
            image = png(row[kind])
            assert image.shape == (112, 112, 3) and image.std() > 10, (row["id"], kind)
    thumbs = sorted(p.name for p in (root / ids["semantic"] / "thumbnails").iterdir())
    assert len(thumbs) == 2 and all(t.endswith(".png") for t in thumbs)     # cached in the session's folder
    browser.type_filter.value = "semantic_miss"
    assert [r["id"] for r in browser.shown] == [ids["semantic"]]
    assert browser.grid.rows[0]["cells"]["words"] == "held, off the asked part (handle)"
    browser.grid.emit({"type": "open", "id": ids["semantic"]})            # a click on the row
    detail = browser.detail.value
    assert ids["semantic"] in detail and "semantic_miss" in detail and browser.grid.active == ids["semantic"]
    assert detail.count("data:image/png;base64,") >= 2 + 1 + 2            # views, P_target, two 3D renders
    assert "Every candidate (rank order)" in detail and "discarded" in detail
    browser.type_filter.value = "grounding_miss"
    assert browser.shown == [] and "no session matches" in browser.detail.value


def test_filters_combine_and_headers_sort(store):
    root, ids = store
    browser = FailureBrowser.open(None, root)                             # the whole store
    browser.type_filter.value = ALL
    assert browser.total == 3 and [v for _, v in browser.category_filter.options] == [ALL, "mug"]
    assert [v for _, v in browser.part_filter.options] == [ALL, "handle"]
    browser.category_filter.value = "mug"
    browser.part_filter.value = "handle"
    browser.search.value = "-sem"
    assert [r["id"] for r in browser.shown] == [ids["semantic"]]
    browser.search.value = ""
    browser.type_filter.value = FAILURES
    assert browser.total == 2
    browser.type_filter.value = ALL
    browser.grid.emit({"type": "sort", "key": "failure_type"})            # a header click: ascending
    assert [r["failure_type"] for r in browser.shown] == ["geometric_miss", "semantic_miss", "success"]
    browser.grid.emit({"type": "sort", "key": "failure_type"})            # again: the other way
    assert [r["failure_type"] for r in browser.shown] == ["success", "semantic_miss", "geometric_miss"]
    assert browser.grid.sort == "failure_type" and browser.grid.descending
    browser.grid.emit({"type": "sort", "key": "DROP TABLE sessions"})     # not a column: ignored
    assert browser.grid.sort == "failure_type"


def test_pages_load_only_the_rows_shown(store, monkeypatch):
    root, ids = store
    for i in range(13):
        link_session(root, ids["success"], f"{ids['success']}-copy{i:02d}")
    SessionStore(root).rebuild_index()
    opened = []
    real_open = SessionStore.open
    monkeypatch.setattr(SessionStore, "open", lambda self, sid, **kw: opened.append(sid) or real_open(self, sid, **kw))
    browser = FailureBrowser.open(None, root, restore=False)
    assert set(opened) == {ids["geometric"], ids["semantic"]}      # the first page: the two failures
    opened.clear()
    browser.type_filter.value = ALL
    assert browser.total == 16 and len(browser.shown) == 12 and "page <b>1</b> of 2" in browser.page_label.value
    first = {r["id"] for r in browser.shown}
    assert set(opened) == first                             # nothing outside the page was opened
    opened.clear()
    browser.next_page()
    assert len(browser.shown) == 4 and set(opened) == {r["id"] for r in browser.shown}
    assert not first & {r["id"] for r in browser.shown}
    browser.next_page()                                     # past the end: stays on the last page
    assert browser.page == 1 and browser.next_button.disabled


def test_selection_goes_to_the_mask_editor_and_a_report_and_survives_a_reopen(store, tmp_path):
    from ovgrasp_studio.notebook.mask_editor import MaskEditor

    root, ids = store
    browser = FailureBrowser.open(None, root)
    browser.type_filter.value = ALL
    browser.sort_by("id")
    picked = [ids["geometric"], ids["semantic"]]
    browser.grid.selected = picked                          # what the checkboxes do
    editor = browser.edit_selected()
    assert isinstance(editor, MaskEditor) and editor.live.id == picked[0]
    chooser = browser.editor_box.children[1]
    chooser.value = picked[1]
    assert browser.editor.live.id == picked[1]
    out = browser.report_selected(tmp_path / "picked.html")
    html = out.read_text()
    assert html.count('<h2 id="case-') == 2 and all(s in html for s in picked)
    browser.select(0)
    state = json.loads(browser.state_path.read_text())
    assert state["selected"] == picked and state["sort"] == "id" and state["type"] == ALL
    again = FailureBrowser.open(None, root)                 # a page reload, then the cell run again
    assert again.state() == browser.state() and again.grid.active == browser.shown[0]["id"]
    assert f"1. {browser.shown[0]['id']} " in again.detail.value


def test_parameter_sets_are_the_sessions_variants(store):
    root, ids = store
    browser = FailureBrowser.open(list(ids.values()), root)
    # build_session stores a "strict" variant; each option is (label shown escaped, the variant's name)
    assert browser.param_filter.options == ((AS_RUN, AS_RUN), ("strict", "strict"))
    browser.type_filter.value = ALL
    browser.param_filter.value = "strict"
    assert browser.total == 3 and {r["tau_s"] for r in browser.shown} == {0.3}
    case = browser.case(ids["success"])
    assert case.params.w_sem == case.live.session.manifest["variants"]["strict"]["params"]["w_sem"]


def test_sessions_without_a_summary_are_listed_and_can_be_indexed(store):
    root, ids = store
    path = root / ids["success"] / "session.json"
    manifest = json.loads(path.read_text())
    del manifest["index_summary"]
    path.write_text(json.dumps(manifest))
    SessionStore(root).rebuild_index()
    browser = FailureBrowser.open(None, root)
    browser.type_filter.value = ALL
    assert browser.total == 3 and "1 without a verdict" in browser.count.value
    assert browser.index_missing() == [ids["success"]]
    assert "without a verdict" not in browser.count.value


def test_browser_on_nothing_openable_is_a_message(store):
    root, _ = store
    browser = FailureBrowser.open(["nope"], root)
    assert isinstance(browser, W.HTML) and "none of the sessions could be opened" in browser.value
