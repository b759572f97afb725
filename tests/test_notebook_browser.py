"""The failure browser: automatic failure types, filters, and each case's figures."""

from __future__ import annotations

import ipywidgets as W


from ovgrasp_studio.notebook.browser import (ALL, AS_RUN, FAILURES, LEVELS, Entry, FailureBrowser,
                                             filter_entries)


def test_filters_combine_type_and_category():
    entries = [Entry("a", "mug", "success", 1, 1, ""), Entry("b", "mug", "geometric_miss", 2, 1, ""),
               Entry("c", "bowl", "semantic_miss", 0, 1, ""), Entry("d", "bowl", "grounding_miss", None, None, "")]
    assert [e.session for e in filter_entries(entries)] == ["b", "c", "d"]            # all failures
    assert [e.session for e in filter_entries(entries, ALL, "bowl")] == ["c", "d"]
    assert [e.session for e in filter_entries(entries, "success", ALL)] == ["a"]
    assert filter_entries(entries, "geometric_miss", "bowl") == []
    assert "no g*" in entries[3].label() and "rank 1" in entries[1].label()


def test_browser_lists_failures_by_type_and_shows_a_case(studio_store):
    root, ids = studio_store
    browser = FailureBrowser.open(list(ids.values()), root)
    assert browser.type_filter.value == FAILURES
    assert sorted(e.failure_type for e in browser.shown) == ["geometric_miss", "semantic_miss"]
    browser.type_filter.value = "semantic_miss"
    assert [e.session for e in browser.shown] == [ids["semantic"]]
    assert "<b>1</b> of 3 sessions match" in browser.count.value
    browser.select(0)
    detail = browser.detail.value
    assert ids["semantic"] in detail and "semantic_miss" in detail
    assert detail.count("data:image/png;base64,") >= 2 + 1 + 2     # views, P_target, two 3D renders
    assert "Views with SAM masks" in detail and "Top grasps" in detail and "Rollouts" in detail
    browser.category_filter.value = ALL
    browser.type_filter.value = "grounding_miss"
    assert browser.shown == [] and "no case matches" in browser.detail.value


def test_every_candidate_carries_a_failure_type(studio_store):
    root, ids = studio_store
    browser = FailureBrowser.open([ids["success"]], root)
    browser.type_filter.value = ALL
    browser.level.value = LEVELS[1]
    k = browser.sessions[ids["success"]].ranking_params()
    assert len(browser.entries) == len(browser.sessions[ids["success"]].rank(k).score_sem)
    kinds = {e.failure_type for e in browser.entries}
    assert "success" in kinds and kinds <= {"success", "semantic_miss", "geometric_miss", "grounding_miss"}
    discarded = [e for e in browser.entries if e.rank is None]
    assert discarded and all("discarded" in e.label() for e in discarded)


def test_parameter_sets_are_the_sessions_variants(studio_store):
    root, ids = studio_store
    browser = FailureBrowser.open(list(ids.values()), root)
    # build_session stores a "strict" variant; each option is (label shown escaped, the variant's name)
    assert browser.param_filter.options == ((AS_RUN, AS_RUN), ("strict", "strict"))
    browser.type_filter.value = ALL
    browser.param_filter.value = "strict"
    assert len(browser.shown) == 3
    live = browser.sessions[ids["success"]]
    assert browser.case(browser.shown[0]).params.w_sem == live.session.manifest["variants"]["strict"]["params"]["w_sem"]


def test_browser_report_button_writes_the_listed_cases(studio_store, tmp_path):
    root, ids = studio_store
    browser = FailureBrowser.open(list(ids.values()), root)
    out = browser.write_report(tmp_path / "failures.html")
    text = out.read_text()
    assert ids["geometric"] in text and ids["semantic"] in text and "<h2 id=\"case-2\"" not in text
    assert "report of 2 session(s) written" in browser.message.value


def test_browser_on_no_openable_session_is_a_message(studio_store):
    root, _ = studio_store
    browser = FailureBrowser.open(["nope"], root)
    assert isinstance(browser, W.HTML) and "none of the sessions could be opened" in browser.value
