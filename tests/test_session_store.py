import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.session import SessionBusyError, SessionStore, validate_session_id


@pytest.fixture
def store(tmp_path):
    return SessionStore(tmp_path / "sessions")


def test_create_write_read_roundtrip(store):
    with store.create("observation", {"object": "mug/003", "seed": 0}, {"n_points": 4096}, label="mug/003") as s:
        with s.stage("observe", input_hash="abc", params={"n": 1}):
            s.save_array("observe", "points", np.arange(12, dtype=np.float32).reshape(4, 3))
            s.save_png("observe", "rgb", np.zeros((4, 5, 3), np.uint8))
            s.save_json("observe", "camera", {"fx": 1.0})
            s.save_table("observe", "table", {"a": np.arange(3), "b": ["x", "y", "z"]})
        s.finish()
        sid = s.id
    s = store.open(sid)
    assert s.status == "complete"
    assert s.stage_is_current("observe", "abc") and not s.stage_is_current("observe", "other")
    record = s.manifest["stages"]["observe"]
    assert record["status"] == "complete" and record["duration_ms"] >= 0
    assert sorted(record["outputs"]) == [f"stages/observe/{n}" for n in ("camera.json", "points.npy", "rgb.png", "table.parquet")]
    np.testing.assert_array_equal(s.load_array("observe", "points"), np.arange(12).reshape(4, 3))
    assert s.load_png("observe", "rgb").shape == (4, 5, 3)
    assert s.load_json("observe", "camera") == {"fx": 1.0}
    assert list(s.load_table("observe", "table")["b"]) == ["x", "y", "z"]
    assert "mug-003" in sid


def test_failed_stage_is_recorded(store):
    s = store.create("observation", {}, {})
    with pytest.raises(RuntimeError):
        with s.stage("observe"):
            raise RuntimeError("boom")
    assert s.manifest["stages"]["observe"]["status"] == "failed"
    assert "boom" in s.manifest["stages"]["observe"]["error"]
    s.close()


@pytest.mark.parametrize("bad", ["../etc", "a/b", "", ".hidden", "x" * 200, "a..b", "/abs"])
def test_bad_session_ids_are_refused(store, bad):
    with pytest.raises(InvalidInputError):
        validate_session_id(bad)
    with pytest.raises(InvalidInputError):
        store.open(bad)


def test_unknown_session_suggests_close_ids(store):
    s = store.create("observation", {}, {}, session_id="mug-run-1")
    s.close()
    with pytest.raises(NotFoundError) as err:
        store.open("mug-run-2")
    assert "mug-run-1" in err.value.hint


def test_corrupt_manifest_and_array_give_clear_errors(store):
    s = store.create("observation", {}, {})
    s.save_array("observe", "points", np.zeros((3, 3)))
    s.finish()
    s.close()
    s.file("observe", "points.npy").write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(InvalidInputError, match="corrupt"):
        store.open(s.id).load_array("observe", "points")
    (s.path / "session.json").write_text("{not json")
    with pytest.raises(InvalidInputError, match="corrupt"):
        store.open(s.id)
    (s.path / "session.json").write_text(json.dumps({"schema_version": 99}))
    with pytest.raises(InvalidInputError, match="schema version"):
        store.open(s.id)


def test_pickled_arrays_are_refused(store):
    s = store.create("observation", {}, {})
    np.save(s.file("observe", "obj.npy").parent.mkdir(parents=True) or s.file("observe", "obj.npy"),
            np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(InvalidInputError):
        s.load_array("observe", "obj")
    s.close()


def test_second_writer_is_refused_and_reader_sees_running(store):
    s = store.create("observation", {}, {})
    with pytest.raises(SessionBusyError):
        store.open(s.id, write=True)
    assert store.open(s.id).status == "running"
    s.close()
    assert store.open(s.id).status == "interrupted"
    store.open(s.id, write=True).close()


def test_annotations_are_append_only(store):
    s = store.create("observation", {}, {})
    a = s.add_annotation("mask", {"view": 0}, reason="wrong part")
    b = s.add_annotation("note", {"text": "<b>hi</b>"})
    assert a.name == "0001-mask.json" and b.name == "0002-note.json"
    assert [r["kind"] for r in s.annotations()] == ["mask", "note"]
    assert s.annotations("mask")[0]["reason"] == "wrong part"
    s.close()


def test_index_lists_and_rebuilds_after_loss_or_corruption(store):
    ids = []
    for i in range(3):
        s = store.create("observation", {"object": f"mug/00{i}"}, {})
        s.finish()
        s.close()
        ids.append(s.id)
    assert [x.id for x in store.list()] == sorted(ids)
    assert {r["object"] for r in store.index.sessions(category="mug")} == {"mug/000", "mug/001", "mug/002"}
    store.index.path.write_bytes(b"this is not sqlite")
    assert [x.id for x in store.list()] == sorted(ids)
    store.index.path.unlink()
    assert len(store.list()) == 3



def test_index_browses_the_summaries_sessions_give_it(store):
    """The browser's query: filters that combine, sorts with the unknown last, pages; a summary
    field of the wrong type is dropped (NULL), never a broken listing."""
    types = ["success", "geometric_miss", "semantic_miss", "grounding_miss"]
    ids = []
    for i in range(10):
        s = store.create("pipeline", {"object": f"{'mug' if i % 2 else 'pan'}/00{i}"}, {})
        verdict = {"best": i, "failure_type": types[i % 4], "score_final": i / 10, "words": f"w{i}", "tau_s": 0.25}
        if i == 3:
            verdict |= {"score_final": "high", "best": 2**70, "held": "yes"}          # hostile types
        summary = {"part": "handle" if i < 5 else None,
                   "verdicts": {"as run": verdict, "strict": verdict | {"failure_type": "success"}}}
        if i == 9:
            summary = "not a dict"
        s.manifest["index_summary"] = summary
        s.finish()
        s.close()
        ids.append(s.id)
    index = store.index
    rows, total = index.browse(sort="score_final", limit=4)
    assert total == 10 and [r["score_final"] for r in rows] == [0.8, 0.7, 0.6, 0.5]
    rows, _ = index.browse(sort="score_final", limit=4, offset=8)
    assert [r["id"] for r in rows] == sorted([ids[3], ids[9]])           # the unknown sort last
    (hostile,) = [r for r in rows if r["id"] == ids[3]]
    assert hostile["best"] is None and hostile["held"] is None and hostile["words"] == "w3"
    rows, total = index.browse(where={"category": "mug", "part": "handle"}, exclude={"failure_type": "success"},
                               sort="id", descending=False)
    assert total == 2 and [r["id"] for r in rows] == sorted([ids[1], ids[3]])
    assert index.browse(parameter_set="strict", where={"failure_type": "success"})[1] == 9
    assert index.browse(lacking=True)[1] == 1 and index.browse(text="PAN/00", limit=0)[1] == 5
    assert index.browse(ids=[ids[0], ids[5], "nope"], limit=0)[1] == 2
    assert index.distinct("part") == ["handle"] and index.distinct("parameter_set") == ["as run", "strict"]
    with pytest.raises(InvalidInputError, match="cannot sort by"):
        index.browse(sort="id; DROP TABLE sessions")
    with pytest.raises(InvalidInputError, match="cannot filter by"):
        index.browse(where={"1=1 OR id": "x"})
    store.index.path.unlink()                                          # rebuilt from the manifests
    assert store.index.browse(where={"failure_type": "semantic_miss"}, limit=0)[1] == 0
    store.list()
    assert store.index.browse(where={"failure_type": "semantic_miss"}, limit=0)[1] == 2

WRITER = textwrap.dedent("""
    import sys, numpy as np
    from ovgrasp_studio.session import SessionStore
    s = SessionStore(sys.argv[1]).open(sys.argv[2], write=True)
    big = np.random.default_rng(0).random((400_000, 3))
    print("ready", flush=True)
    i = 0
    while True:
        big[0, 0] = i
        s.save_array("observe", "points", big)
        s.save_json("observe", "meta", {"i": i})
        i += 1
""")


@pytest.mark.slow
def test_kill_mid_write_leaves_no_corrupt_file(store):
    s = store.create("observation", {}, {})
    s.save_array("observe", "points", np.zeros((2, 3)))
    s.close()
    for delay in (0.05, 0.13, 0.31):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(store.root), s.id], stdout=subprocess.PIPE)
        assert proc.stdout.readline().strip() == b"ready"
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        reader = store.open(s.id)
        points = reader.load_array("observe", "points")  # old or new, never half
        assert points.shape in {(2, 3), (400_000, 3)}
        if reader.file("observe", "meta.json").exists():
            assert "i" in reader.load_json("observe", "meta")
        store.open(s.id, write=True).close()   # the next writer sweeps temp files
        assert not list(s.path.rglob(".*.tmp-*"))
