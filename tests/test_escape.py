"""User text escaped for the terminal, local paths kept out of reports, and the notebook asset
guard parsing the URL's host (issue #19)."""

import pytest

from ovgrasp_studio.escape import for_terminal, without_local_paths
from ovgrasp_studio.notebook.viewer import _import_notebook_viewer, is_local_asset
from ovgrasp_studio.errors import OvgraspError
from ovgrasp_studio.session import SessionStore


@pytest.mark.parametrize("raw, shown", [
    ("grasp the mug", "grasp the mug"),
    ("\x1b[2Jclear", "\\x1b[2Jclear"),
    ("\x1b]0;title\x07", "\\x1b]0;title\\x07"),
    ("abc\u202edef", "abc\\u202edef"),
    ("two\nlines\r", "two\\nlines\\r"),
    ("zero\u200bwidth \u2066isolate\u2069", "zero\\u200bwidth \\u2066isolate\\u2069"),
    ("tasse à café", "tasse à café"),
    (None, ""),
])
def test_for_terminal_escapes_every_control_character(raw, shown):
    assert for_terminal(raw) == shown


def test_without_local_paths(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    store = tmp_path / "store"
    text = (f"{store}/abc/session.json is corrupt; {tmp_path}/x.ply; /etc/secret/file.json missing; "
            "see https://example.org/a/b")
    out = without_local_paths(text, store)
    assert str(tmp_path) not in out and "/etc/secret" not in out
    assert "<store>/abc/session.json" in out and "./x.ply" in out and ".../file.json" in out
    assert "https://example.org/a/b" in out


def test_a_reports_left_out_list_names_no_local_path(tmp_path):
    from ovgrasp_studio.report.write import collect_cases

    store = SessionStore(tmp_path / "sessions")
    s = store.create("pipeline", {}, {})
    s.close()
    (s.path / "session.json").write_text("{not json")
    cases, problems = collect_cases([s.id], store_root=store.root)
    assert cases == [] and len(problems) == 1
    assert s.id in problems[0] and "corrupt" in problems[0]
    assert str(tmp_path) not in problems[0] and "<store>" in problems[0]


@pytest.mark.parametrize("asset, local", [
    ("inline", True), ("serve-local", True),
    ("http://127.0.0.1:8080/widget.js", True), ("http://localhost/x.js", True), ("https://[::1]:9/x", True),
    ("http://127.0.0.1.evil.example/widget.js", False),
    ("http://127.0.0.1@evil.example/widget.js", False),
    ("http://localhost.evil.example/", False),
    ("https://cdn.example.org/rerun.js", False),
    ("http://127.0.0.1:notaport/", False),
    ("file:///etc/passwd", False), ("", False),
])
def test_the_notebook_asset_guard_parses_the_host(asset, local, monkeypatch):
    assert is_local_asset(asset) is local
    if not local:
        monkeypatch.setenv("RERUN_NOTEBOOK_ASSET", asset)
        with pytest.raises(OvgraspError, match="from the internet"):
            _import_notebook_viewer()


def test_a_default_report_path_through_a_planted_link_is_refused(studio_store, tmp_path):
    from support.studio import copy_session

    from ovgrasp_studio.errors import InvalidInputError
    from ovgrasp_studio.report.write import write_report

    root, ids = studio_store
    store = tmp_path / "sessions"
    store.mkdir()
    sid = copy_session(root, ids["success"], ids["success"] + "-linked", dest_root=store)
    outside = tmp_path / "outside"
    outside.mkdir()
    (store / sid / "reports").symlink_to(outside, target_is_directory=True)
    with pytest.raises(InvalidInputError, match="symbolic link"):
        write_report(sid, store_root=store)
    assert list(outside.iterdir()) == []


def test_the_w_sem_range_text_includes_zero():
    """w_sem = 0 is allowed (geometry-only): its message says [0, 1], not (0, 1] (issue #19)."""
    from ovgrasp_studio.errors import InvalidInputError
    from ovgrasp_studio.ranking import RankingParams

    with pytest.raises(InvalidInputError, match=r"w_sem=1.5 is outside \[0, 1\]"):
        RankingParams(tau_s=0.5, w_sem=1.5)
    with pytest.raises(InvalidInputError, match=r"delta=0.0 is outside \(0, 0.5\]"):
        RankingParams(tau_s=0.5, delta=0.0)
    assert RankingParams(tau_s=0.5, w_sem=0.0).w_geo == 1.0


def test_record_prints_its_notes_escaped(tmp_path, monkeypatch, capsys):
    import ovgrasp_studio.recording as recording
    from ovgrasp_studio.cli import main

    rrd = tmp_path / "recording.rrd"
    rrd.write_bytes(b"x")

    def fake(session, store_root=None, notes=None):
        notes.append("stages/parse/target.json left out: 'grasp\x1b[2J the\u202e mug\nforged line'")
        return rrd

    monkeypatch.setattr(recording, "write_recording", fake)
    assert main(["record", "20261218-000000-x-000000", "--store", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\u202e" not in out and "\\x1b[2J" in out and out.count("\n") == 2


def test_a_nan_pose_is_called_non_finite_not_a_shape_error():
    import numpy as np

    from ovgrasp_studio.errors import InvalidInputError
    from ovgrasp_studio.simulation.trial import check_pose

    pose = np.eye(4)
    pose[0, 3] = np.nan
    with pytest.raises(InvalidInputError, match="grasp holds NaN or infinite values"):
        check_pose(pose, "grasp")
    with pytest.raises(InvalidInputError, match=r"must be a 4x4 matrix, got shape \(3, 3\)"):
        check_pose(np.eye(3), "grasp")
