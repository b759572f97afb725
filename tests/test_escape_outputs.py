"""A hostile instruction through every output path (issue #19: "text from users is escaped
wherever it is printed"). The text holds ANSI CSI and OSC sequences, a BEL, U+202E, a newline
that would forge a line, and ``<script>``; it is planted in a copy of the synthetic session
(the manifest's instruction, the parsed target's prompt and words, the simulated outcomes'
detail, the scene segmentation's rule and warnings, the verdict's detail), in command-line
arguments, and in paths. Each path must show it neutralised: no control character (a line
break only where the tool breaks lines), no U+202E, no markup, no forged line, and the text
still visible in its escaped form.

Paths checked (and how):

Terminal (CLI text mode; --json is json.dumps, ASCII with every control character escaped)
  - every verb's text output: cli/common.emit escapes line by line (the safety net)
  - `sessions list` (rows; its "left out" lines are in tests/test_store_hostile.py)
  - `rerank SESSION`: cli/result_text.format_result (instruction, prompt, warnings, wrong-object
    note, failure, finger parts, part, grounding reason, ranking note, session and recording
    paths) and the variant line; the stage lines and recording notes on stderr
  - `run --resume`, `run`, `demo`: the same format_result (not run here: the pipeline)
  - `record SESSION`: the recording path and its notes
  - `report SESSION -o PATH`: the report and PDF paths
  - `parse TEXT`: object, part, reference and prompt (repr), modifiers, relation
  - `view`: the "Rerun web viewer for PATH" line (recording.viewer.serve_viewer)
  - `observe`: "key: value" lines (read, not run: it renders a scene; the emit net covers it)
  - `datagen`: failed instance lines; `bench run`: errored-trial lines, the interrupted line (read)
  - every `error:` / `hint:` line (cli.main), e.g. a --mesh path or a session id that quotes input
  - record_result's "warning: recording not written" and "recording: LEVEL: note" lines (stderr)
Recording (Rerun; the .rrd's text, captured from every log and send_columns call)
  - the summary TextDocument (markdown: for_terminal, then markdown escaping)
  - the segmentation TextDocument, the TextLog notes, AnyValues descriptions
  - labels of grasps and masks, the ranking table's outcome and failure-type columns
HTML report (report/page.esc = escape.for_html) and the studio's failure browser detail (the same
  case_section)
PDF (report/pdf.py: every Text artist of the summary and case pages, image captions included;
  the rollout plot's title drawn by PIL)
Notebook widgets (notebook/html.esc = escape.for_html)
  - tuning.header_html, verdict_html, ranking_rows (H.table), message()
  - mask_preview.now_html and before_after_html (raw columns for the badges: every other cell escaped)
  - browser: the grid's cells (notebook/browser._cell) and the filters' option labels (shown)
"""

import contextlib
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest
from support.studio import copy_session

from ovgrasp_studio.cli import main

HOSTILE = "\x1b[2J\x1b]0;owned\x07<script>alert(1)</script> \u202etxt.exe\nforged line"
HOSTILE_DIR = HOSTILE.replace("/", "|")                 # the same as a folder name: the store lies below one
SHOWN = ("\\x1b[2J", "\\u202e", "\\n")               # how its escaped form reads (before HTML escaping)


def plant(path: Path) -> None:
    """Write HOSTILE into the session's text fields (a folder received from someone else)."""
    def rewrite(rel, change):
        file = path / rel
        data = json.loads(file.read_text())
        change(data)
        file.write_text(json.dumps(data))

    rewrite("session.json", lambda m: m["inputs"].update(instruction=HOSTILE))
    rewrite("stages/parse/target.json", lambda t: t.update(raw=HOSTILE, prompt=HOSTILE, passed_through=[HOSTILE]))
    rewrite("stages/simulate/outcomes.json", lambda o: [x.update(detail=HOSTILE) for x in o if x])
    rewrite("stages/segment_scene/segmentation.json", lambda s: s.update(rule=HOSTILE, warnings=[HOSTILE]))
    rewrite("stages/judge/verdict.json", lambda v: v.update(detail=HOSTILE))


@pytest.fixture(scope="module")
def hostile(studio_store, tmp_path_factory):
    root, ids = studio_store
    store = tmp_path_factory.mktemp("hostile") / HOSTILE_DIR
    store.mkdir()
    sid = copy_session(root, ids["success"], ids["success"] + "-hostile", plant, dest_root=store)
    return store, sid


def assert_terminal_safe(text: str) -> None:
    for line in text.split("\n"):
        assert line.isprintable(), f"control or bidi character reached the terminal: {line!r}"
        assert not line.startswith("forged line"), f"a newline in a value forged a line: {text!r}"


def assert_shown_escaped(text: str) -> None:
    assert any(s in text for s in SHOWN), f"the hostile text is not shown at all: {text[:400]!r}"


def assert_html_safe(html: str) -> None:
    assert "<script" not in html.lower() and "\u202e" not in html
    assert all(ch.isprintable() or ch in "\n" for ch in html), "a control character in the HTML"
    assert "\nforged line" not in html
    assert "&lt;script&gt;" in html and "\\u202e" in html


def cli(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


# --- terminal ------------------------------------------------------------------------------
CLI_CASES = {
    "sessions list": lambda store, sid, tmp: ["sessions", "list", "--store", str(store)],
    "rerank": lambda store, sid, tmp: ["rerank", sid, "--w-sem", "0.6", "--store", str(store)],
    "record": lambda store, sid, tmp: ["record", sid, "--store", str(store)],
    "report": lambda store, sid, tmp: ["report", sid, "--pdf", "-o", str(tmp / f"{HOSTILE_DIR}.html"),
                                       "--store", str(store)],
    "parse": lambda store, sid, tmp: ["parse", HOSTILE],
    "error: a session id": lambda store, sid, tmp: ["rerank", HOSTILE, "--store", str(store)],
    "error: a --mesh path": lambda store, sid, tmp: ["run", "--mesh", f"{HOSTILE}.obj", "--instruction", "grasp it",
                                                     "--store", str(store)],
    "error: a --scene file": lambda store, sid, tmp: ["run", "--scene", str(tmp / HOSTILE), "--instruction", "x",
                                                      "--store", str(store)],
}


@pytest.mark.parametrize("case", list(CLI_CASES))
def test_cli_text_output_is_escaped(hostile, tmp_path, case):
    store, sid = hostile
    (tmp_path / "sub").mkdir()
    code, out, err = cli(CLI_CASES[case](store, sid, tmp_path / "sub"))
    assert code in (0, 2), (code, out, err)
    assert_terminal_safe(out)
    assert_terminal_safe(err)
    if case != "parse":                     # the rules parser keeps words only: nothing hostile is left to show
        assert_shown_escaped(out + err)
    if case.startswith("error"):
        assert code == 2 and "error: " in err
    if case == "report":
        assert_html_safe(next((tmp_path / "sub").glob("*.html")).read_text())


def test_the_emit_net_escapes_what_a_verb_forgot(capsys):
    from argparse import Namespace

    from ovgrasp_studio.cli.common import emit

    emit(Namespace(json=False), {"x": HOSTILE}, f"observe: {HOSTILE}\nsecond line")
    out = capsys.readouterr().out
    assert all(line.isprintable() for line in out.rstrip("\n").split("\n")) and "second line" in out
    emit(Namespace(json=True), {"x": HOSTILE}, "")
    assert capsys.readouterr().out.isascii()


def test_the_view_line_is_escaped(monkeypatch):
    from ovgrasp_studio.recording import viewer

    class Server:
        recording, url = Path(f"/tmp/{HOSTILE}.rrd"), "http://127.0.0.1:1/"

        def running(self):
            return False

        def stop(self):
            pass

    monkeypatch.setattr(viewer, "start_viewer", lambda *a, **k: Server())
    lines = []
    viewer.serve_viewer("x", out=lines.append)
    assert_terminal_safe(lines[0])
    assert "\\u202e" in lines[0] and lines[0].count("\n") == 2


def test_record_results_warning_lines_are_escaped(hostile, capsys):
    from ovgrasp_studio.recording import record_result

    store, _ = hostile
    record_result({"session": HOSTILE}, store_root=store)
    err = capsys.readouterr().err
    assert "warning: recording not written" in err
    assert_terminal_safe(err)


# --- the recording -------------------------------------------------------------------------
class Captured:
    """A RecordingStream stand-in that keeps every string logged (archetypes and columns)."""

    def __init__(self):
        self.texts: list[tuple[str, str]] = []

    def _walk(self, path, value):
        if isinstance(value, str):
            self.texts.append((path, value))
        elif isinstance(value, (list, tuple)):
            for v in value:
                self._walk(path, v)
        elif isinstance(value, dict):
            for v in value.values():
                self._walk(path, v)
        elif hasattr(value, "as_component_batches"):
            for batch in value.as_component_batches():
                self._walk(path, batch.as_arrow_array().to_pylist())
        elif hasattr(value, "as_arrow_array"):
            self._walk(path, value.as_arrow_array().to_pylist())
        elif isinstance(value, np.ndarray) and value.dtype.kind in "UO":
            self._walk(path, value.tolist())
        elif hasattr(value, "__iter__") and not isinstance(value, (bytes, np.ndarray)):
            for v in value:
                self._walk(path, v)

    def log(self, path, *archetypes, **kwargs):
        self.texts.append(("entity path", path))
        self._walk(path, list(archetypes))

    def send_columns(self, path, indexes=(), columns=(), **kwargs):
        self.texts.append(("entity path", path))
        self._walk(path, list(columns))

    def __getattr__(self, name):           # set_time, send_blueprint, ...: nothing to show
        return lambda *a, **k: None


def test_every_text_in_the_recording_is_escaped(hostile):
    from ovgrasp_studio.recording.data import SessionData
    from ovgrasp_studio.recording.write import log_session
    from ovgrasp_studio.session import SessionStore

    store, sid = hostile
    rec = Captured()
    with SessionStore(store).open(sid) as session:
        data = SessionData(session)
        log_session(rec, data, data.files.ranked_order())
    texts = [t for _, t in rec.texts]
    assert texts and any(any(s in t for s in SHOWN) for t in texts), "the hostile text never reached the recording"
    for where, text in rec.texts:
        assert "\u202e" not in text and "\x1b" not in text and "\x07" not in text, (where, text[:300])
        assert "\nforged line" not in text, (where, text[:300])
        assert all(ch.isprintable() or ch == "\n" for ch in text), (where, text[:300])
    summary = next(t for p, t in rec.texts if p == "/info/summary")     # markdown: no markup gets through either
    assert "\\\\u202e" in summary and "<script>" not in summary and "\\<script\\>" in summary


# --- HTML and PDF reports ------------------------------------------------------------------
def test_the_html_report_and_the_browser_detail_are_escaped(hostile, tmp_path):
    from ovgrasp_studio.pipeline.sessions import open_live
    from ovgrasp_studio.report import build, page, write_report
    from ovgrasp_studio.report.cases import Case
    from ovgrasp_studio.report.write import html_figures

    store, sid = hostile
    out = write_report(sid, tmp_path / "report.html", store_root=store)
    assert_html_safe(out.read_text())
    case = Case.load(open_live(sid, store), None)
    assert_html_safe(page.case_section(0, case, html_figures(build.case_figures(case), width=200)))


def test_every_text_of_the_pdf_is_escaped(hostile, monkeypatch):
    from PIL import ImageDraw

    from ovgrasp_studio.pipeline.sessions import open_live
    from ovgrasp_studio.report import build, pdf
    from ovgrasp_studio.report.cases import Case

    drawn = []
    original = ImageDraw.ImageDraw.text
    monkeypatch.setattr(ImageDraw.ImageDraw, "text",
                        lambda self, xy, text, *a, **k: (drawn.append(text), original(self, xy, text, *a, **k))[1])
    store, sid = hostile
    case = Case.load(open_live(sid, store), None)
    figs = build.case_figures(case)
    pages = []                                                    # every page the flow saves
    save = pdf.PdfPages.savefig
    monkeypatch.setattr(pdf.PdfPages, "savefig", lambda self, fig=None, **k: (pages.append(fig), save(self, fig, **k))[1])
    pdf.pdf_bytes(f"report of {HOSTILE}", [case, case], [figs, figs], [f"{HOSTILE}: corrupt"])   # two: the summary too
    texts = [t.get_text() for fig in pages for t in fig.texts]
    texts += [ax.title.get_text() for fig in pages for ax in fig.axes] + drawn
    assert any(any(s in t for s in SHOWN) for t in texts)
    for text in texts:
        assert "\u202e" not in text and "\x1b" not in text and "\x07" not in text, text[:300]
        assert not re.search(r"^forged line", text, re.M), text[:300]


# --- notebook widgets ----------------------------------------------------------------------
def test_the_notebook_fragments_are_escaped(hostile):
    from ovgrasp_studio.notebook import html as H
    from ovgrasp_studio.notebook import mask_preview, tuning
    from ovgrasp_studio.notebook.browser import _cell, shown
    from ovgrasp_studio.pipeline.sessions import open_live

    store, sid = hostile
    live = open_live(sid, store)
    ranking = live.rank()
    verdict = live.verdict(ranking)
    hostile_verdict = verdict | {"failure_type": HOSTILE}
    fragments = {
        "header": tuning.header_html(live),
        "verdict": tuning.verdict_html(live, ranking, verdict | {"detail": HOSTILE}),
        "ranking table": H.table(tuning.RANKING_HEADER, tuning.ranking_rows(live, ranking), raw_columns=(6, 7)),
        "message": H.message("error", HOSTILE, HOSTILE),
        "now": mask_preview.now_html(live, hostile_verdict | {"best": HOSTILE}, 3),
        "before/after": mask_preview.before_after_html(live, verdict, 3, {"target_size": 4, "best": HOSTILE,
                                                                          "outcome": HOSTILE,
                                                                          "failure_type": HOSTILE}, 5, 6, False),
    }
    for name, fragment in fragments.items():
        assert "<script" not in fragment.lower() and "\u202e" not in fragment and "\x1b" not in fragment, name
        assert "\nforged line" not in fragment, name
    assert "&lt;script&gt;" in fragments["header"] and "\\u202e" in fragments["before/after"]
    label = _cell(HOSTILE)                                       # a grid cell of the session browser
    assert label.isprintable() and "\\u202e" in label
    (option, value), = shown([HOSTILE])                          # a filter's option: escaped label, own value
    assert option.isprintable() and "\\u202e" in option and value == HOSTILE


def test_the_browser_grid_shows_a_hostile_category_escaped(hostile):
    pytest.importorskip("ipywidgets")
    from ovgrasp_studio.notebook.browser import FailureBrowser
    from ovgrasp_studio.session import SessionStore

    store, sid = hostile
    from ovgrasp_studio.notebook.browser import ALL

    browser = FailureBrowser(SessionStore(store), [sid], restore=False)
    browser.type_filter.value = ALL
    for widget in (browser.category_filter, browser.part_filter, browser.param_filter):
        assert all(label.isprintable() for label, _ in widget.options)
    assert browser.grid.rows, browser.count.value
    texts = [row["sub"] for row in browser.grid.rows] + [v for row in browser.grid.rows for v in row["cells"].values()
                                                          if isinstance(v, str)]
    assert any("\\u202e" in t for t in texts) and all(t.isprintable() for t in texts)