"""A session folder received from someone else, or a careless value, never harms anything outside
the store, and one bad session never breaks the listing of the others (issue #19)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from ovgrasp_studio import atomic, locks
from ovgrasp_studio.cli import main
from ovgrasp_studio.errors import InvalidInputError, OvgraspError
from ovgrasp_studio.session import SessionStore


@pytest.fixture
def store(tmp_path):
    return SessionStore(tmp_path / "sessions")


@pytest.fixture
def victim(tmp_path):
    """A file of the user's outside the store that a planted link points at."""
    path = tmp_path / "home" / ".bashrc"
    path.parent.mkdir()
    path.write_text("export PATH=$PATH:~/bin\n")
    return path


def finished(store, **inputs):
    s = store.create("observation", inputs, {})
    s.finish()
    s.close()
    return s


# --- locks ------------------------------------------------------------------------------
@pytest.mark.parametrize("how", ["rerank", "resume", "delete"])
def test_a_symlinked_lock_never_touches_its_target(store, victim, how):
    s = finished(store)
    (s.path / ".lock").unlink()
    (s.path / ".lock").symlink_to(victim)
    with pytest.raises(locks.UnsafeLockError, match="symbolic link"):
        if how == "delete":
            store.delete(s.id)
        else:
            store.open(s.id, write=True)
    assert victim.read_text() == "export PATH=$PATH:~/bin\n"
    assert store.open(s.id).status == "complete"        # readers are unaffected


def test_a_lock_file_is_never_truncated_and_must_be_a_regular_file(store, tmp_path):
    s = finished(store)
    (s.path / ".lock").write_text("kept as it is")
    store.open(s.id, write=True).close()
    assert (s.path / ".lock").read_text() == "kept as it is"
    (s.path / ".lock").unlink()
    os.mkfifo(s.path / ".lock")                           # a FIFO must not hang the open
    with pytest.raises(locks.UnsafeLockError, match="not a regular file"):
        store.open(s.id, write=True)
    assert not locks.held(s.path / ".lock")


def test_the_holder_of_a_lock_is_named_from_the_kernel(store):
    s = store.create("observation", {}, {})
    with pytest.raises(OvgraspError, match=f"pid {os.getpid()}"):
        store.open(s.id, write=True)
    s.close()


def test_the_bench_results_lock_refuses_a_symlink(tmp_path, victim):
    from ovgrasp_studio.bench.results import ResultsFolder
    from ovgrasp_studio.bench.suite import BenchConfig

    out = tmp_path / "run"
    out.mkdir()
    (out / ".lock").symlink_to(victim)
    with pytest.raises(locks.UnsafeLockError):
        ResultsFolder.for_run(out, BenchConfig(categories=("box",), trials_per_category=1), tmp_path / "s",
                              command="x", machine={"date": "now"})
    assert victim.read_text().startswith("export")


# --- symlinked folders and files ------------------------------------------------------------
def test_symlinked_stage_folders_and_files_are_refused(store, tmp_path, victim):
    s = store.create("observation", {}, {})
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (s.path / "stages").mkdir()
    (s.path / "stages" / "observe").symlink_to(outside, target_is_directory=True)
    with pytest.raises(InvalidInputError, match="symbolic link"):
        s.save_array("observe", "points", np.zeros((2, 3)))
    with pytest.raises(InvalidInputError, match="symbolic link"):
        s.load_array("observe", "points")
    assert list(outside.iterdir()) == []
    (s.path / "stages" / "observe").unlink()
    (s.path / "stages" / "observe").mkdir()
    (s.path / "stages" / "observe" / "meta.json").symlink_to(victim)
    with pytest.raises(InvalidInputError, match="symbolic link"):
        s.save_json("observe", "meta", {"a": 1})
    with pytest.raises(InvalidInputError, match="symbolic link"):
        s.load_json("observe", "meta")
    (s.path / "annotations").symlink_to(outside, target_is_directory=True)
    with pytest.raises(InvalidInputError, match="symbolic link"):
        s.add_annotation("note", {})
    s.close()
    assert victim.read_text().startswith("export") and list(outside.iterdir()) == []


def test_a_symlinked_session_folder_is_refused_and_reported(store, tmp_path, capsys):
    real = finished(store, object="mug/003")
    elsewhere = tmp_path / "elsewhere"
    os.rename(real.path, elsewhere)
    (store.root / real.id).symlink_to(elsewhere, target_is_directory=True)
    for call in (lambda: store.open(real.id), lambda: store.open(real.id, write=True),
                 lambda: store.delete(real.id)):
        with pytest.raises(InvalidInputError, match="symbolic link"):
            call()
    sessions, problems = store.listing()
    assert sessions == [] and [p.id for p in problems] == [real.id] and "symbolic link" in problems[0].reason
    assert (elsewhere / "session.json").exists()
    assert main(["sessions", "list", "--store", str(store.root)]) == 0
    assert real.id in capsys.readouterr().err


def test_a_symlinked_manifest_is_refused(store, victim):
    s = finished(store)
    (s.path / "session.json").unlink()
    (s.path / "session.json").symlink_to(victim)
    with pytest.raises(InvalidInputError, match="symbolic link"):
        store.open(s.id)
    assert victim.read_text().startswith("export")


def test_cli_prints_error_and_hint_for_a_planted_lock(store, victim, capsys):
    s = finished(store)
    (s.path / ".lock").unlink()
    (s.path / ".lock").symlink_to(victim)
    assert main(["rerank", s.id, "--w-sem", "0.5", "--store", str(store.root)]) == 2
    err = capsys.readouterr().err
    assert "error: lock file" in err and "hint:" in err
    assert victim.read_text().startswith("export")


# --- temp files ---------------------------------------------------------------------------
def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_opening_for_writing_removes_only_provably_stale_temp_files(store):
    s = finished(store)
    inputs = s.path / "inputs"
    inputs.mkdir()
    users = [inputs / ".scan.tmp-01.ply", s.path / ".notes.tmp-x"]
    for f in users:
        f.write_text("mine")
    live = atomic.temp_path(s.path / "recording.rrd")              # this (live) process's temp file
    live.write_text("being written")
    stale = atomic.temp_path(s.path / "session.json")
    stale = stale.with_name(stale.name.replace(f"-{os.getpid()}-", f"-{dead_pid()}-"))
    stale.write_text("half")
    store.open(s.id, write=True).close()
    assert all(f.read_text() == "mine" for f in users)
    assert live.exists() and not stale.exists()


@pytest.mark.parametrize("write", ["write_json", "create_temp+commit", "session file"])
def test_every_atomic_write_fsyncs_the_file_then_its_folder(tmp_path, monkeypatch, write):
    """A rename is durable only once the folder is fsynced (a crash could otherwise lose it)."""
    import stat

    synced, real = [], os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(stat.S_ISDIR(os.fstat(fd).st_mode)), real(fd))[1])
    target = tmp_path / "a" / "x.json"
    if write == "write_json":
        atomic.write_json(target, {"a": 1}, root=tmp_path)
    elif write == "create_temp+commit":
        atomic.commit(atomic.create_temp(target, root=tmp_path), target)
    else:
        s = SessionStore(tmp_path / "sessions").create("observation", {}, {})
        synced.clear()
        s.save_json("observe", "meta", {"a": 1})
        s.close()
    assert synced[-2:] == [False, True]                 # the file's data, then the folder holding its name


def test_temp_names_carry_host_and_pid():
    tmp = atomic.temp_path("/x/session.json")
    assert tmp.name.startswith(".session.json.tmp-") and f"-{os.getpid()}-" in tmp.name
    assert not atomic.is_stale_temp(tmp)                   # we are alive
    assert not atomic.is_stale_temp("/x/.scan.tmp-01.ply")


def test_a_failed_index_rebuild_leaves_no_temp_file(store, monkeypatch):
    finished(store)
    import sqlite3

    def boom(*a, **k):
        raise sqlite3.OperationalError("disk full")

    monkeypatch.setattr("ovgrasp_studio.session.index.session_row", boom)
    with pytest.raises(sqlite3.OperationalError):
        store.rebuild_index()
    assert [p.name for p in store.root.iterdir() if ".tmp-" in p.name] == []


# --- one bad session never breaks the listing --------------------------------------------
def test_a_huge_or_negative_seed_is_refused_before_a_session_exists(store, capsys):
    for seed in ("99999999999999999999999", "-1"):
        assert main(["observe", "--object", "mug/003", "--seed", seed, "--store", str(store.root)]) == 2
        err = capsys.readouterr().err
        assert "error: --seed" in err and "hint:" in err
    assert main(["run", "--object", "mug/003", "--instruction", "grasp the mug by its handle",
                 "--seed", "99999999999999999999999", "--store", str(store.root)]) == 2
    assert "error: --seed" in capsys.readouterr().err
    assert list(store.root.glob("2*")) == []
    with pytest.raises(InvalidInputError, match="seed"):
        store.create("observation", {"seed": 10**30}, {})
    assert not store.root.exists() or store.list() == []


@pytest.mark.parametrize("edit, reason", [
    (lambda m: m | {"index_candidates": ["stages/judge/index_rows.json"]}, "index_candidates"),
    (lambda m: m | {"index_candidates": "../../etc/passwd"}, "index_candidates"),
    (lambda m: m | {"inputs": m["inputs"] | {"object": ["mug/003"]}}, "inputs.object"),
    (lambda m: m | {"inputs": m["inputs"] | {"seed": 10**30}}, "seed"),
    (lambda m: m | {"inputs": m["inputs"] | {"instruction": {"a": 1}}}, "inputs.instruction"),
    (lambda m: m | {"id": "someone-else"}, "belongs to session"),
    (lambda m: [m], "not a JSON object"),
    (lambda m: m | {"variants": [["strict", {}]]}, "variants"),            # found by the record fuzz
    (lambda m: m | {"variants": {"strict": "tau_s0.3"}}, "variants"),
])
def test_a_manifest_with_wrong_types_is_reported_by_id_not_fatal(store, edit, reason, capsys):
    good = finished(store, object="mug/001")
    bad = finished(store, object="mug/002")
    manifest = json.loads((bad.path / "session.json").read_text())
    (bad.path / "session.json").write_text(json.dumps(edit(manifest)))
    store.index.path.unlink()                                   # the rebuild path
    for _ in range(2):                                          # and the incremental one
        sessions, problems = store.listing()
        assert [s.id for s in sessions] == [good.id]
        assert [p.id for p in problems] == [bad.id] and reason in problems[0].reason
    assert main(["sessions", "list", "--store", str(store.root)]) == 0
    out = capsys.readouterr()
    assert good.id in out.out and bad.id in out.err and reason in out.err
    assert main(["sessions", "list", "--json", "--store", str(store.root)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["problems"][0]["id"] == bad.id


def test_bad_candidate_rows_are_reported(store):
    s = store.create("pipeline", {"object": "mug/003"}, {})
    s.save_json("judge", "index_rows", {"idx": "not a list"})
    s.manifest["index_candidates"] = "stages/judge/index_rows.json"
    s.finish()
    s.close()
    store.index.path.unlink()
    sessions, problems = store.listing()
    assert sessions == [] and "not a list" in problems[0].reason


def test_a_corrupt_session_does_not_force_a_rebuild_every_listing(store, monkeypatch):
    finished(store)
    bad = finished(store)
    (bad.path / "session.json").write_text("{not json")
    assert [p.id for p in store.listing()[1]] == [bad.id]
    rebuilds = []
    monkeypatch.setattr(store.index, "rebuild", lambda *a, **k: rebuilds.append(1))
    reads = []
    real_entry = store._entry
    monkeypatch.setattr(store, "_entry", lambda folder: reads.append(folder.name) or real_entry(folder))
    for _ in range(3):
        assert [p.id for p in store.listing()[1]] == [bad.id]
    assert rebuilds == [] and reads == []
    manifest = json.loads((store.root / store.list()[0].id / "session.json").read_text())
    (bad.path / "session.json").write_text(json.dumps(manifest | {"id": bad.id}))   # fixed by hand
    sessions, problems = store.listing()
    assert problems == [] and bad.id in [s.id for s in sessions] and reads == [bad.id]


def test_a_rebuild_racing_a_finishing_run_does_not_list_it_interrupted(store):
    s = store.create("observation", {}, {})
    stale = dict(s.manifest)                                    # what a racing rebuild read
    s.finish()
    s.close()
    store.index.rebuild([(stale, None)])                        # ...and swapped in after finish
    assert store.list()[0].status == "complete"


def test_sessions_list_escapes_terminal_control_characters(store, capsys):
    evil = "grasp\x1b[2J\x1b]0;owned\x07 the mug\u202e\nfake-session  complete"
    finished(store, object="mug/003", instruction=evil)
    assert main(["sessions", "list", "--store", str(store.root)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\u202e" not in out and "\x07" not in out
    assert out.count("\n") == 1 and "\\x1b[2J" in out and "\\u202e" in out and "\\n" in out


def test_messages_that_misled(store):
    """'did you mean' names only close ids, not every session of the same day; a corrupt stage
    file's hint does not send the user to `run --resume` (which keeps the stage)."""
    day = [store.create("observation", {}, {}, session_id=f"20261218-0900{i:02d}-mug-003-aa00{i:02d}") for i in range(3)]
    for s in day:
        s.close()
    with pytest.raises(OvgraspError) as info:
        store.open("20261218-090000-box-044-ffffff")
    assert "did you mean" not in info.value.hint
    with pytest.raises(OvgraspError) as info:
        store.open("20261218-090001-mug-003-aa0001x")
    assert "did you mean 20261218-090001-mug-003-aa0001" in info.value.hint
    s = store.open(day[0].id, write=True)
    s.save_array("observe", "points", np.zeros((2, 3)))
    s.file("observe", "points.npy").write_bytes(b"\x93NUMPY{garbage")
    with pytest.raises(InvalidInputError, match="corrupt") as info:
        s.load_array("observe", "points")
    assert "--resume" not in info.value.hint
    s.close()


def test_an_interrupted_session_opened_for_writing_is_called_interrupted(store):
    """Not "is running" (rerank's message) for a session whose writer died (issue #19)."""
    from ovgrasp_studio.pipeline.run import rerank

    s = store.create("pipeline", {}, {})
    assert s.status == "running"                         # its own writer
    s.close()
    with store.open(s.id, write=True) as again:
        assert again.status == "interrupted"
        again.save_manifest()                            # a resumed run writes: running again
        assert again.status == "running"
    with pytest.raises(OvgraspError, match="is interrupted, not complete"):
        rerank(s.id, store_root=store.root, w_sem=0.5)


def test_a_mistyped_store_is_an_error_and_creates_no_folder(tmp_path, capsys):
    typo = tmp_path / "sesions"
    with pytest.raises(OvgraspError, match="no session store at"):
        SessionStore(typo).listing()
    with pytest.raises(OvgraspError, match="no session"):
        SessionStore(typo).open("20261218-000000-x-000000")
    assert main(["sessions", "list", "--store", str(typo)]) == 2
    assert "error: no session store" in capsys.readouterr().err
    assert not typo.exists()
    SessionStore(typo).create("observation", {}, {}).close()     # the first session makes it
    assert len(SessionStore(typo).list()) == 1


def test_a_store_not_made_yet_holds_no_complete_sessions(tmp_path):
    from ovgrasp_studio.pipeline.sessions import complete_session_ids

    assert complete_session_ids(tmp_path / "fresh") == [] and not (tmp_path / "fresh").exists()


# --- found by the fuzz (tests/support/fuzz.py) ----------------------------------------------
def test_record_leaves_out_a_stage_file_of_another_json_type(studio_store, tmp_path, capsys):
    """segmentation.json holding ``null`` (or a list) cost the whole recording an AttributeError."""
    from support.studio import copy_session

    root, ids = studio_store
    sid = copy_session(root, ids["success"], "null-segmentation", dest_root=tmp_path,
                       edit=lambda path: (path / "stages/segment_scene/segmentation.json").write_text("null"))
    assert main(["record", sid, "--store", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "the scene segmentation left out: malformed stage file (AttributeError" in out
    assert (tmp_path / sid / "recording.rrd").is_file()


@pytest.mark.parametrize("flags", [["--port", "-1"], ["--web-port", "70000"], ["--port", "99999999999999999999"]])
def test_view_refuses_a_port_out_of_range_before_anything_starts(tmp_path, capsys, flags):
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(b"")
    assert main(["view", str(rrd), *flags]) == 2              # was an OverflowError traceback
    assert f"error: {flags[0]} {flags[1]} is not a TCP port" in capsys.readouterr().err
