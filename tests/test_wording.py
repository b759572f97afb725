"""A grasp held off the asked part never reads "success": one wording (pipeline/wording.py) on
every surface that shows an outcome: the panel, the browser's rows, the mask editor's preview,
the report, the terminal, the --json document."""

from __future__ import annotations

import json
import re

from ovgrasp_studio.cli.result_text import format_result
from ovgrasp_studio.notebook.browser import FailureBrowser
from ovgrasp_studio.notebook.mask_editor import MaskEditor
from ovgrasp_studio.notebook.tuning import SessionPanel, ranking_rows
from ovgrasp_studio.pipeline.run import result_record
from ovgrasp_studio.pipeline.wording import held_words, outcome_words, verdict_words
from ovgrasp_studio.report import write_report
from ovgrasp_studio.session import SessionStore

OFF = "held, off the asked part (handle)"


def text(html: str) -> str:
    return re.sub(r"<[^>]+>", " ", html)


def test_the_words_for_every_outcome():
    assert held_words(True, "success", True, "handle") == "held, on the handle"
    assert held_words(True, "success", False, "handle") == OFF
    assert held_words(True, "success", None, "handle") == "held (on the handle: not judged)"
    assert held_words(True, "success", False, None) == "held"            # no part asked for: any hold
    assert held_words(False, "slipped_during_lift", False, "handle") == "not held: slipped_during_lift"
    assert outcome_words(None, None, "handle") == "not simulated"
    no_grasp = verdict_words({"best": None, "reason": "P_target is empty"}, "handle")
    assert no_grasp == "no grasp chosen: P_target is empty"
    assert verdict_words({"best": 3, "success": None, "reason": "not simulated"}, "handle") == "not simulated"


def test_a_hold_off_the_part_reads_so_in_the_panel_browser_and_editor(studio_store):
    root, ids = studio_store
    panel = SessionPanel.open(ids["semantic"], root, viewer=False)
    assert OFF in text(panel.verdict_html.value) and "success" not in text(panel.verdict_html.value)
    (row,) = [r for r in ranking_rows(panel.live, panel.live.rank()) if r[1] == panel.verdict["best"]]
    assert row[6] == OFF                                   # the ranking table's "cached outcome" column

    browser = FailureBrowser.open([ids["semantic"]], root, restore=False)
    (row,) = browser.grid.rows
    assert row["cells"]["failure_type"] == "semantic_miss" and row["cells"]["words"] == OFF
    assert "success" not in json.dumps(row["cells"])
    browser.select(0)                                      # every candidate: each says its own hold
    table = browser.detail.value.split("Every candidate (rank order)")[1]
    for cells in re.findall(r"<tr>(.*?)</tr>", table)[1:]:
        if "semantic_miss" in cells:
            assert "held, off the asked part" in cells, cells
        elif ">success<" in cells:
            assert "held, on the handle" in cells, cells

    editor = MaskEditor.open(ids["semantic"], 0, root)
    assert OFF in text(editor.preview_html.value) and "success" not in text(editor.preview_html.value)


def test_a_hold_off_the_part_reads_so_in_the_report_terminal_and_json(studio_store, tmp_path):
    root, ids = studio_store
    html = write_report([ids["semantic"]], tmp_path / "r.html", store_root=root).read_text()
    facts = html.split('<h2 id="case-0"')[1]
    outcome = re.search(r"<th>outcome</th><td>(.*?)</td>", facts).group(1)
    assert outcome.startswith(f"{OFF} — ") and "success" not in outcome    # the detail follows
    top = facts.split("<h3>Top candidates</h3>")[1]                  # g*'s row of the candidate table
    assert OFF in top
    with SessionStore(root).open(ids["success"]) as s:
        record = result_record(s)
    assert record["best"]["outcome"]["reason"] == "success"          # MuJoCo's own word, kept in the record
    assert record["best"]["outcome"]["text"] == "held, on the handle"   # ... and what it means for the asked part
    # the semantic copy's stored verdict predates its edited outcome: the terminal is fed a miss directly
    record["best"]["outcome"] |= {"semantic_ok": False, "finger_parts": ["body", "body"], "contact_dist_m": None}
    record["timings_ms"] = {"total": 1.0}
    line = next(ln for ln in format_result(record).splitlines() if ln.startswith("MuJoCo"))
    assert line == f"MuJoCo       {OFF}; fingers on body / body"
