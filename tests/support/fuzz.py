"""Hostile inputs for the store, the readers and the CLI, and one sandbox that judges each run.

Used by tests/test_fuzz_reliability.py (Hypothesis drives it, every input must pass) and by
benchmarks/bench_reliability.py (the same strategies, every outcome counted).

Every input runs in a fresh sandbox: ``store/`` (the session store, also $OVGRASP_SESSIONS),
``inputs/`` (the files handed to the readers), ``outside/`` (a victim file and folder that
planted links point at) and ``cwd/`` (the working folder). An input passes when it ends
without a traceback (only OvgraspError, or exit status 0/2 from the CLI), within HANG_S
seconds, and nothing outside ``store/`` and ``inputs/`` was created, changed or removed.

The verbs' targets stop where input validation ends, so nothing heavy runs: ``view`` never
starts a server (every command line holds something invalid, and a viewer start would be a
failure), ``record`` writes the recording of a real session (support/synthetic.py, built
once per process, copied by hard links) with 1-3 of its files damaged, and ``run`` stops at
the pipeline's first stage (``ValidationPassed``): the session was created and its inputs
copied, nothing was observed.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import string
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from ovgrasp_studio.errors import OvgraspError

HANG_S = 20.0
VICTIM_TEXT = "export PATH=$PATH:~/bin\n"


class Hang(BaseException):
    """An input ran past HANG_S."""


@contextlib.contextmanager
def time_limit(seconds: float):
    def _alarm(signum, frame):
        raise Hang(f"no answer within {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


class Sandbox:
    def __init__(self, base: Path):
        self.base = Path(base)
        self.store, self.inputs = self.base / "store", self.base / "inputs"
        self.outside, self.cwd = self.base / "outside", self.base / "cwd"
        for folder in (self.store, self.inputs, self.outside / "folder", self.cwd):
            folder.mkdir(parents=True, exist_ok=True)
        self.victim = self.outside / "victim.txt"
        self.victim.write_text(VICTIM_TEXT)

    def snapshot(self) -> dict[str, tuple]:
        """Every entry outside store/ and inputs/ (links not followed), with what would change."""
        seen = {}
        for here, dirs, files in os.walk(self.base):
            rel_here = Path(here).relative_to(self.base)
            if rel_here.parts[:1] in (("store",), ("inputs",)):
                dirs[:] = []
                continue
            for name in dirs + files:
                if not rel_here.parts and name in ("store", "inputs"):
                    continue                   # their own mtimes change with what is inside
                st_ = os.lstat(Path(here) / name)
                seen[str(rel_here / name)] = (st_.st_mode, st_.st_size, st_.st_mtime_ns)
        return seen


@dataclass
class Tally:
    """What the bench reports; the test asserts on each outcome instead."""
    tried: int = 0
    passed: int = 0
    expected_errors: int = 0
    tracebacks: list = field(default_factory=list)
    hangs: list = field(default_factory=list)
    outside: list = field(default_factory=list)
    by_target: dict = field(default_factory=dict)


def run_case(sandbox: Sandbox, target: str, fn, *args, tally: Tally | None = None) -> str | None:
    """Run one input; returns None when it passed, else what went wrong (and tallies it)."""
    before = sandbox.snapshot()
    out, err = io.StringIO(), io.StringIO()
    problem, kind = None, "ok"
    old_cwd = os.getcwd()
    os.chdir(sandbox.cwd)
    env_before = os.environ.get("OVGRASP_SESSIONS")
    os.environ["OVGRASP_SESSIONS"] = str(sandbox.store)
    try:
        with time_limit(HANG_S), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = fn(sandbox, *args)
        if code not in (None, 0, 2):
            problem, kind = f"exit status {code}", "traceback"
        elif code == 2:
            kind = "error"
            if "error:" not in err.getvalue() and "usage:" not in err.getvalue():
                problem, kind = f"exit 2 without an error: line: {err.getvalue()[-300:]!r}", "traceback"
    except OvgraspError:
        kind = "error"
    except SystemExit as exc:                 # argparse: usage error, status 2
        kind = "error" if exc.code in (0, 2) else "traceback"
        problem = None if kind == "error" else f"SystemExit({exc.code!r})"
    except Hang as exc:
        problem, kind = str(exc), "hang"
    except Exception:                          # noqa: BLE001 - exactly what the fuzz looks for
        problem, kind = traceback.format_exc(limit=-6), "traceback"
    finally:
        os.chdir(old_cwd)
        if env_before is None:
            os.environ.pop("OVGRASP_SESSIONS", None)
        else:
            os.environ["OVGRASP_SESSIONS"] = env_before
    after = sandbox.snapshot()
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    if sandbox.victim.exists() and not sandbox.victim.is_symlink() and sandbox.victim.read_text() != VICTIM_TEXT:
        changed.append("outside/victim.txt (content)")
    if changed and problem is None:
        problem, kind = f"files outside the store: {changed[:5]}", "outside"
    if tally is not None:
        tally.tried += 1
        counts = tally.by_target.setdefault(target, {"tried": 0, "failed": 0})
        counts["tried"] += 1
        if problem is None:
            tally.passed += 1
            tally.expected_errors += kind == "error"
        else:
            counts["failed"] += 1
            {"traceback": tally.tracebacks, "hang": tally.hangs, "outside": tally.outside}[kind].append(
                {"target": target, "input": repr(args)[:300], "problem": problem[-1500:]})
    return None if problem is None else f"{target}: {kind}: {problem}"


# --- strategies ---------------------------------------------------------------------------
json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=True) | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=8)

MANIFEST_PATHS = ("id", "schema_version", "kind", "status", "created", "updated", "inputs", "inputs.object",
                  "inputs.seed", "inputs.instruction", "inputs.category", "inputs.source", "inputs.points_copy",
                  "params", "stages", "stages.observe", "stages.observe.status", "stages.observe.outputs",
                  "index_candidates", "variants", "software", "models", "last_run")
PLANTS = ("none", "lock->victim", "stages->outside", "manifest->victim", "annotations->outside",
          "index->victim", "judge rows->victim")


def _set(obj: dict, path: str, value, delete: bool) -> None:
    *parents, last = path.split(".")
    for p in parents:
        if not isinstance(obj.get(p), dict):
            obj[p] = {}
        obj = obj[p]
    if delete:
        obj.pop(last, None)
    else:
        obj[last] = value


@st.composite
def manifests(draw):
    """(bytes of a session.json, a planted link): valid manifests with 1-3 fields changed to
    other types or deleted, whole JSON values, or raw bytes."""
    plant = draw(st.sampled_from(PLANTS))
    shape = draw(st.sampled_from(("mutated", "mutated", "mutated", "value", "bytes")))
    if shape == "bytes":
        return draw(st.binary(max_size=300)), plant
    if shape == "value":
        return json.dumps(draw(json_values)).encode(), plant
    manifest = {"schema_version": 1, "id": "SID", "kind": "pipeline", "created": "2026-12-18T00:00:00Z",
                "updated": "2026-12-18T00:00:00Z", "status": "complete",
                "inputs": {"object": "mug/003", "instruction": "grasp the mug by its handle", "seed": 0,
                           "category": "mug", "source": "object"},
                "params": {}, "software": {}, "models": {}, "variants": {},
                "index_candidates": "stages/judge/index_rows.json",
                "stages": {"observe": {"status": "complete", "outputs": []}}}
    for _ in range(draw(st.integers(1, 3))):
        _set(manifest, draw(st.sampled_from(MANIFEST_PATHS)), draw(json_values), draw(st.booleans()))
    return json.dumps(manifest).replace('"SID"', '"__SID__"').encode(), plant


def write_session(sandbox: Sandbox, sid: str, data: bytes, plant: str) -> Path:
    folder = sandbox.store / sid
    (folder / "stages" / "judge").mkdir(parents=True, exist_ok=True)
    (folder / "session.json").write_bytes(data.replace(b"__SID__", sid.encode()))
    (folder / "stages" / "judge" / "index_rows.json").write_text(json.dumps([{"idx": 0, "score_final": 0.5}]))
    victim, outside = sandbox.victim, sandbox.outside / "folder"
    links = {"lock->victim": (folder / ".lock", victim), "manifest->victim": (folder / "session.json", victim),
             "stages->outside": (folder / "stages" / "observe", outside),
             "annotations->outside": (folder / "annotations", outside),
             "index->victim": (sandbox.store / "index.sqlite", victim),
             "judge rows->victim": (folder / "stages" / "judge" / "index_rows.json", victim)}
    if plant in links:
        link, to = links[plant]
        if link.exists() or link.is_symlink():
            link.unlink()
        link.symlink_to(to)
    return folder


def fuzz_manifest(sandbox: Sandbox, data: bytes, plant: str) -> int | None:
    from ovgrasp_studio.cli import main
    from ovgrasp_studio.session import SessionStore

    good = "20261218-000000-good-000000"
    write_session(sandbox, good, MANIFEST_OK, "none")
    sid = "20261218-000000-fuzz-000000"
    write_session(sandbox, sid, data, plant)
    store = SessionStore(sandbox.store)
    sessions, problems = store.listing()             # must never raise: one bad session is reported
    if good not in [s.id for s in sessions]:
        raise AssertionError(f"a good session vanished from the listing: {sessions} / {problems}")
    for write in (False, True):
        with contextlib.suppress(OvgraspError):
            store.open(sid, write=write).close()
    with contextlib.suppress(OvgraspError):
        store.delete(sid) if plant != "none" else None
    code = main(["sessions", "list"])
    if code != 0:
        raise AssertionError(f"sessions list exited {code}")
    return main(["rerank", sid, "--w-sem", "0.5", "--store", str(sandbox.store)])


MANIFEST_OK = json.dumps({"schema_version": 1, "id": "__SID__", "kind": "observation", "status": "complete",
                          "created": "x", "updated": "x", "inputs": {}, "params": {}, "stages": {}}).encode()

STAGE_FILES = ("points.npy", "bundle.npz", "meta.json", "rgb.png", "table.parquet")


def _valid_stage_bytes(name: str) -> bytes:
    buf = io.BytesIO()
    if name.endswith(".npy"):
        np.save(buf, np.arange(12, dtype=np.float32).reshape(4, 3))
    elif name.endswith(".npz"):
        np.savez_compressed(buf, a=np.arange(5), b=np.ones((2, 2)))
    elif name.endswith(".json"):
        buf.write(b'{"fx": 1.0, "list": [1, 2, 3]}')
    elif name.endswith(".png"):
        from PIL import Image

        Image.fromarray(np.zeros((4, 5, 3), np.uint8)).save(buf, format="PNG")
    else:
        import pyarrow as pa
        import pyarrow.parquet as pq

        sink = pa.BufferOutputStream()
        pq.write_table(pa.table({"a": np.arange(3)}), sink)
        buf.write(sink.getvalue().to_pybytes())
    return buf.getvalue()


@st.composite
def stage_files(draw):
    """(file name, bytes): a valid stage file truncated, bit-flipped, spliced with junk, or
    replaced by random bytes; or a pickled array where plain arrays belong."""
    name = draw(st.sampled_from(STAGE_FILES))
    valid = _valid_stage_bytes(name)
    how = draw(st.sampled_from(("truncate", "flip", "splice", "random", "pickle")))
    if how == "truncate":
        return name, valid[:draw(st.integers(0, len(valid)))]
    if how == "flip":
        data = bytearray(valid)
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(data) - 1))
            data[i] ^= 1 << draw(st.integers(0, 7))
        return name, bytes(data)
    if how == "splice":
        at = draw(st.integers(0, len(valid)))
        return name, valid[:at] + draw(st.binary(max_size=64)) + valid[at:]
    if how == "pickle" and name.endswith((".npy", ".npz")):
        buf = io.BytesIO()
        payload = np.array([{"__reduce__": "os.system"}], dtype=object)
        (np.save(buf, payload, allow_pickle=True) if name.endswith(".npy") else np.savez(buf, a=payload))
        return name, buf.getvalue()
    return name, draw(st.binary(max_size=512))


def fuzz_stage_file(sandbox: Sandbox, name: str, data: bytes) -> None:
    from ovgrasp_studio.session import SessionStore

    store = SessionStore(sandbox.store)
    with store.create("observation", {}, {}, session_id="20261218-000000-stage-000000") as s:
        path = s.file("observe", name)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        stem, suffix = name.rsplit(".", 1)
        loader = {"npy": s.load_array, "npz": s.load_npz, "json": s.load_json, "png": s.load_png,
                  "parquet": s.load_table}[suffix]
        loader("observe", stem)


PLY_FORMATS = ("ascii", "binary_little_endian", "binary_big_endian", "utf8", "")
PLY_TYPES = ("float", "double", "uchar", "int", "char", "short", "uint", "float32", "list uchar int", "bogus")
number = st.one_of(st.integers(-10, 10).map(str), st.floats(-1e3, 1e3).map(repr),
                   st.sampled_from(("nan", "inf", "-inf", "1e999", "x", "", "0x10")))


@st.composite
def ply_bytes(draw):
    """A PLY: a header from plausible and implausible lines, and a body that may or may not fit it."""
    fmt = draw(st.sampled_from(PLY_FORMATS))
    count = draw(st.sampled_from(("0", "1", "3", "70", "-1", "99999999999", "x", "")))
    props = draw(st.lists(st.tuples(st.sampled_from(PLY_TYPES),
                                    st.sampled_from(("x", "y", "z", "nx", "red", "part_id", "q"))),
                          min_size=0, max_size=6))
    header = ["ply", f"format {fmt} 1.0", f"element vertex {count}"]
    header += [f"property {t} {n}" for t, n in props]
    if draw(st.booleans()):
        header.insert(draw(st.integers(1, len(header))), draw(st.sampled_from(
            ("element face 2", "property list uchar int vertex_indices", "comment hi", "obj_info x", "junk line"))))
    if draw(st.integers(0, 9)):
        header.append("end_header")
    head = ("\n".join(header) + "\n").encode("ascii")
    if fmt == "ascii" or draw(st.booleans()):
        rows = draw(st.lists(st.lists(number, max_size=8).map(" ".join), max_size=80))
        body = ("\n".join(rows) + "\n").encode()
    else:
        body = draw(st.binary(max_size=2000))
    return head + body


@st.composite
def npz_bytes(draw):
    buf = io.BytesIO()
    arrays = {}
    for key in draw(st.lists(st.sampled_from(("points", "colors", "normals", "part_id", "object_id", "x")),
                             max_size=4, unique=True)):
        n = draw(st.integers(0, 80))
        cols = draw(st.sampled_from((3, 2, 1)))
        kind = draw(st.sampled_from(("f4", "f8", "u1", "i4", "c8", "U2")))
        arrays[key] = (np.random.default_rng(draw(st.integers(0, 99))).random((n, cols)) * 300).astype(kind)
    np.savez(buf, **arrays)
    data = buf.getvalue()
    if draw(st.booleans()):
        cut = draw(st.integers(0, len(data)))
        data = data[:cut]
    return data


def fuzz_cloud(sandbox: Sandbox, suffix: str, data: bytes) -> None:
    from ovgrasp_studio.perception.io import read_cloud

    path = sandbox.inputs / f"cloud{suffix}"
    path.write_bytes(data)
    read_cloud(path)


@st.composite
def mesh_bytes(draw):
    """(suffix, bytes): OBJ text with odd vertices and face indices, or an STL (ASCII or binary)
    whose counts may lie."""
    kind = draw(st.sampled_from((".obj", ".stl", ".stl-binary", ".off", ".ply")))
    if kind == ".obj":
        lines = []
        for _ in range(draw(st.integers(0, 20))):
            if draw(st.booleans()):
                lines.append("v " + " ".join(draw(st.lists(number, min_size=0, max_size=4))))
            else:
                idx = st.one_of(st.integers(-5, 12).map(str), st.sampled_from(("0", "x", "1/2/3", "", "99999999")))
                lines.append("f " + " ".join(draw(st.lists(idx, min_size=0, max_size=5))))
        return ".obj", "\n".join(lines).encode()
    if kind == ".stl":
        facets = draw(st.lists(st.lists(st.lists(number, min_size=3, max_size=3).map(" ".join), min_size=3,
                                        max_size=3), max_size=6))
        body = "".join("facet normal 0 0 1\nouter loop\n" + "".join(f"vertex {v}\n" for v in f)
                       + "endloop\nendfacet\n" for f in facets)
        return ".stl", f"solid x\n{body}endsolid x\n".encode()
    if kind == ".stl-binary":
        count = draw(st.sampled_from((0, 1, 2, 5, 2**31)))
        return ".stl", b"\0" * 80 + int(count).to_bytes(4, "little") + draw(st.binary(max_size=300))
    return kind, draw(st.binary(max_size=400))


def fuzz_mesh(sandbox: Sandbox, suffix: str, data: bytes) -> None:
    from ovgrasp_studio.objects.mesh_io import read_mesh

    path = sandbox.inputs / f"mesh{suffix}"
    path.write_bytes(data)
    read_mesh(path)


instructions = st.one_of(
    st.text(max_size=80),
    st.lists(st.sampled_from(("grasp", "the", "mug", "by", "its", "handle", "pick", "up", "bottle", "neck", "\x1b[2J",
                              "\u202e", "\n", "of", "a", "and", "knife's", "blade", "…", "杯子")), max_size=12).map(" ".join))


def fuzz_instruction(sandbox: Sandbox, text: str) -> None:
    from ovgrasp_studio.escape import for_terminal
    from ovgrasp_studio.grounding.instruction import parse_instruction

    shown = for_terminal(text)
    if not shown.isprintable():
        raise AssertionError(f"for_terminal left a control character in {shown!r}")
    parse_instruction(text)


flag_value = st.one_of(st.sampled_from(("0", "-1", "1", "99999999999999999999999", "nan", "inf", "-0", "1e9", "",
                                        "0.5", "2", "abc", "a/b", "../x", "\x1b[2J", "mug/003", "box,box", "1,,2")),
                       st.text(alphabet=string.printable, max_size=10))

BENCH_FLAGS = ("--categories", "--trials-per-category", "--seed", "--candidates", "--steps", "--sampler",
               "--temperature", "--views", "--top-band", "--methods", "--steps-trials", "--steps-grid",
               "--robustness-trials", "--visible-ratios", "--densities", "--workers", "--suite")
RUN_FLAGS = ("--candidates", "--steps", "--sampler", "--temperature", "--seed", "--views", "--sam-mode",
             "--top-band", "--scorer", "--tau-s", "--delta", "--r-grip", "--w-sem", "--scale")


@st.composite
def argvs(draw):
    """Command lines that must end in a clear error before any heavy work starts: each names
    something that does not exist (a session, a file) or a Ray it may not start."""
    which = draw(st.sampled_from(("bench", "run-object", "run-mesh", "rerank", "resume", "report", "observe")))
    flags = []
    pool = BENCH_FLAGS if which == "bench" else RUN_FLAGS
    for _ in range(draw(st.integers(0, 4))):
        flags += [draw(st.sampled_from(pool)), draw(flag_value)]
    missing = "no-such-" + draw(st.text(alphabet=string.ascii_lowercase, min_size=1, max_size=6))
    if which == "bench":
        return ["bench", "run", "--executor", "ray", "--out", "OUT", "--store", "STORE", *flags]
    if which == "run-object":
        return ["run", "--object", f"{missing}/000", "--instruction", draw(instructions), "--store", "STORE", *flags]
    if which == "run-mesh":
        parts = []
        for _ in range(draw(st.integers(0, 3))):
            parts += ["--part", draw(st.one_of(flag_value, st.builds("{}={}".format, flag_value, flag_value)))]
        return ["run", "--mesh", f"{missing}.obj", *parts, "--instruction", "grasp it", "--store", "STORE", *flags]
    if which == "rerank":
        return ["rerank", draw(st.one_of(flag_value, st.just(missing))), "--store", "STORE", *flags[:4]]
    if which == "resume":
        return ["run", "--resume", draw(st.one_of(flag_value, st.just(missing))), "--store", "STORE"]
    if which == "report":
        return ["report", draw(st.one_of(flag_value, st.just(missing))), "-o", "OUT.html", "--store", "STORE"]
    return ["observe", "--object", f"{missing}/000", "--seed", draw(flag_value), "--store", "STORE"]


def fuzz_cli(sandbox: Sandbox, argv: list[str]) -> int:
    from ovgrasp_studio.cli import main

    real = [str(sandbox.store) if a == "STORE" else str(sandbox.store / "run") if a == "OUT"
            else str(sandbox.store / "report.html") if a == "OUT.html" else a for a in argv]
    return main(real)


# --- view: argument parsing, never a server ----------------------------------------------
BAD_PORTS = ("-1", "65536", "70000", "99999999999999999999", "abc", "", "1e3", "0x10", "8080.0")


@st.composite
def view_argvs(draw):
    """A `view` command line that must end in a clear error before a viewer starts: a missing or
    malformed session id, a recording path that is missing or not a file, or a bad port."""
    which = draw(st.sampled_from(("missing id", "bad id", "not a recording", "bad port", "same ports")))
    ports = []
    any_port = st.one_of(st.sampled_from(BAD_PORTS), st.integers(1, 65535).map(str))
    for flag in ("--port", "--web-port"):
        if draw(st.booleans()):
            ports += [flag, draw(any_port)]
    if which == "missing id":
        target = "no-such-" + draw(st.text(alphabet=string.ascii_lowercase, min_size=1, max_size=6))
    elif which == "bad id":
        target = draw(flag_value)
    elif which == "not a recording":
        target = draw(st.sampled_from(("MISSING.rrd", "FOLDER.rrd", "inputs/../x.rrd")))
    else:
        target = draw(st.sampled_from(("FILE.rrd", "LINK.rrd")))
        port = draw(st.integers(1, 65535).map(str))
        # last: argparse keeps the last of a repeated flag
        ports += ["--port", draw(st.sampled_from(BAD_PORTS))] if which == "bad port" else ["--port", port,
                                                                                          "--web-port", port]
    return ["view", target, *ports, "--store", "STORE"]


class ViewerStarted(AssertionError):
    """The fuzz made a command line that would start a viewer: the strategy is wrong."""


def fuzz_view(sandbox: Sandbox, argv: list[str]) -> int:
    from unittest import mock

    from ovgrasp_studio.cli import main

    (sandbox.inputs / "FOLDER.rrd").mkdir(exist_ok=True)
    (sandbox.inputs / "FILE.rrd").write_bytes(b"not a recording")
    link = sandbox.inputs / "LINK.rrd"
    link.unlink(missing_ok=True)
    link.symlink_to(sandbox.victim)
    named = {"STORE": str(sandbox.store), **{k: str(sandbox.inputs / k) for k in
                                             ("MISSING.rrd", "FOLDER.rrd", "FILE.rrd", "LINK.rrd")}}

    def started(*args, **kwargs):
        raise ViewerStarted(f"a viewer would start for {argv}")

    with mock.patch("ovgrasp_studio.recording.viewer.rerun_command", started):     # what start_viewer runs last
        return main([named.get(a, a) for a in argv])


# --- record: a real session with damaged files ----------------------------------------------
_TEMPLATE: list = []            # (store root, session id) of the session built once per process


def template_session() -> tuple[Path, str]:
    """A small complete session (support/synthetic.py: ~10 s), built on first use."""
    if not _TEMPLATE:
        import atexit
        import shutil
        import tempfile

        from support.synthetic import PARAMS, build_session

        root = Path(tempfile.mkdtemp(prefix="ovgrasp-fuzz-template-"))
        atexit.register(shutil.rmtree, root, True)
        _TEMPLATE.append((root, build_session(root, params=PARAMS, variant=False)))
    return _TEMPLATE[0]


SESSION_FILES = ("session.json", "stages/observe/scene_points.npy", "stages/observe/observation.json",
                 "stages/observe/rgb.png", "stages/views/views.npz", "stages/segment/masks_0.npz",
                 "stages/score/scores.parquet", "stages/fuse/point_scores.npy", "stages/fuse/best_masks.json",
                 "stages/generate/poses.npy", "stages/generate/trajectory.npz", "stages/rank/best.json",
                 "stages/rank/ranking.parquet", "stages/judge/verdict.json", "stages/judge/candidates.parquet",
                 "stages/simulate/outcomes.json", "stages/rollouts/rollout_0.npz", "stages/parse/target.json",
                 "stages/segment_scene/segmentation.json", "stages/segment_scene/scene_labels.npy",
                 "stages/contacts/contact_dist.npy", "stages/assess/q_geo.npy")
RECORD_MANIFEST_PATHS = MANIFEST_PATHS + ("stages.rank.status", "stages.judge", "stages.rank.outputs",
                                          "inputs.source", "params.tau_s", "params.n_views", "params.r_grip")


@st.composite
def session_damage(draw):
    """1-3 changes to a real session folder: a file truncated, bit-flipped, replaced by random
    bytes or another JSON value, deleted, or made a link out of the store; or a manifest field
    changed to another type or deleted."""
    changes = []
    for _ in range(draw(st.integers(1, 3))):
        rel = draw(st.sampled_from(SESSION_FILES))
        how = draw(st.sampled_from(("truncate", "flip", "random", "json", "delete", "link", "manifest")))
        if how == "truncate":
            arg = draw(st.floats(0, 1))
        elif how == "flip":
            arg = draw(st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 7)), min_size=1,
                                max_size=8))
        elif how == "random":
            arg = draw(st.binary(max_size=256))
        elif how == "json":
            arg = draw(json_values)
        elif how == "link":
            arg = draw(st.booleans())             # True: the file's stage folder, False: the file itself
        elif how == "manifest":
            rel, arg = "session.json", (draw(st.sampled_from(RECORD_MANIFEST_PATHS)), draw(json_values),
                                        draw(st.booleans()))
        else:
            arg = None
        changes.append((rel, how, arg))
    return changes


def _damage(sandbox: Sandbox, folder: Path, rel: str, how: str, arg) -> None:
    path = folder / rel
    if not path.is_file() or path.is_symlink():
        return                                    # an earlier change removed it (or its folder)
    data = path.read_bytes()
    path.unlink()                                 # a hard link to the template: never write through it
    if how == "truncate":
        path.write_bytes(data[:int(arg * len(data))])
    elif how == "flip":
        data = bytearray(data)
        for where, bit in arg:
            if data:
                data[int(where * len(data))] ^= 1 << bit
        path.write_bytes(bytes(data))
    elif how == "random":
        path.write_bytes(arg)
    elif how == "json":
        path.write_text(json.dumps(arg))
    elif how == "link":
        if arg and path.parent.name != folder.name:
            import shutil

            shutil.rmtree(path.parent)
            path.parent.symlink_to(sandbox.outside / "folder")
        else:
            path.symlink_to(sandbox.victim)
    elif how == "manifest":
        try:
            manifest = json.loads(data)
            _set(manifest, arg[0], arg[1], arg[2])
            data = json.dumps(manifest).encode()
        except (ValueError, TypeError, AttributeError):
            pass                                  # already damaged past parsing: left as it is
        path.write_bytes(data)


def fuzz_record(sandbox: Sandbox, changes: list) -> int:
    import shutil

    from ovgrasp_studio.cli import main

    root, sid = template_session()
    folder = sandbox.store / sid
    shutil.copytree(root / sid, folder, copy_function=os.link, ignore=shutil.ignore_patterns(".lock", "*.rrd"))
    for rel, how, arg in changes:
        _damage(sandbox, folder, rel, how, arg)
    return main(["record", sid, "--store", str(sandbox.store)])


# --- run: flags and sources up to the end of input validation -------------------------------
class ValidationPassed(Exception):
    """`run` got past its input validation: the session exists, its first stage would start."""


@st.composite
def run_argvs(draw):
    """`run` command lines: a source (library object, mesh with parts, point cloud, scene file,
    none or two), an instruction (or none), careless flag values; placeholders name the sandbox's
    files (MESH, PART, CLOUD, SCENE, BADSCENE, MISSING)."""
    kind = draw(st.sampled_from(("object", "object?", "mesh", "mesh", "points", "scene", "scene?", "none", "two")))
    src = {"object": ["--object", "mug/003"], "object?": ["--object", draw(flag_value)], "mesh": ["--mesh", "MESH"],
           "points": ["--points", "CLOUD"], "scene": ["--scene", "SCENE"], "scene?": ["--scene", "BADSCENE"],
           "none": [], "two": ["--object", "mug/003", "--points", "CLOUD"]}[kind]
    if kind == "mesh":
        for _ in range(draw(st.integers(0, 3))):
            name = draw(st.one_of(st.sampled_from(("handle", "body", "a/b", "", "x y", "\x1b[2J", "..")), flag_value))
            src += ["--part", draw(st.sampled_from((f"{name}=PART", f"{name}=MISSING", name, f"={name}")))]
        if draw(st.booleans()):
            src += ["--scale", draw(flag_value)]
    instruction = draw(st.one_of(st.just("grasp the mug by its handle"), instructions, st.none()))
    flags = [] if instruction is None else ["--instruction", instruction]
    for _ in range(draw(st.sampled_from((0, 0, 1, 2, 4)))):       # often none: more inputs pass validation
        flags += [draw(st.sampled_from(RUN_FLAGS)), draw(st.one_of(flag_value, st.sampled_from(("8", "3", "0.3"))))]
    if draw(st.integers(0, 9)) == 0:
        flags += ["--resume", draw(st.one_of(flag_value, st.just("no-such-session")))]
    return ["run", *src, *flags, "--store", "STORE"]


def _run_inputs(sandbox: Sandbox) -> dict[str, str]:
    import trimesh

    from ovgrasp_studio.perception.cloud import PointCloud
    from ovgrasp_studio.perception.io import write_ply

    mesh, part = sandbox.inputs / "box.obj", sandbox.inputs / "part.obj"
    trimesh.creation.box((0.06, 0.04, 0.1)).export(mesh)
    trimesh.creation.box((0.02, 0.02, 0.02)).export(part)
    cloud = sandbox.inputs / "cloud.ply"
    points = np.random.default_rng(0).random((200, 3)) * 0.1
    write_ply(cloud, PointCloud(points=points.astype(np.float32), colors=np.full((200, 3), 128, np.uint8)))
    (sandbox.inputs / "scene.json").write_text(json.dumps({"objects": ["mug/003", "bowl/041"]}))
    (sandbox.inputs / "bad_scene.json").write_text('{"objects": [1, {}], "x": ')
    return {"STORE": str(sandbox.store), "MESH": str(mesh), "PART": str(part), "CLOUD": str(cloud),
            "SCENE": str(sandbox.inputs / "scene.json"), "BADSCENE": str(sandbox.inputs / "bad_scene.json"),
            "MISSING": str(sandbox.inputs / "missing.stl")}


def fuzz_run(sandbox: Sandbox, argv: list[str]) -> int:
    from unittest import mock

    from ovgrasp_studio.cli import main

    named = _run_inputs(sandbox)

    def execute(*args, **kwargs):
        raise ValidationPassed()

    real = [named.get(a, a) for a in argv]
    real = [a.replace("=PART", "=" + named["PART"]).replace("=MISSING", "=" + named["MISSING"]) for a in real]
    with mock.patch("ovgrasp_studio.pipeline.run._execute", execute), \
            mock.patch("ovgrasp_studio.pipeline.models.ModelRegistry.prefetch", lambda self, params: None):
        try:
            return main(real)
        except ValidationPassed:
            return 0


def prepare(target: str) -> None:
    """What a target needs before its inputs are judged (outside their time limit)."""
    if target == "record":
        template_session()


# target name -> (runner, strategy of its argument tuples); the CI test's examples of each
TARGETS = {
    "manifest": (fuzz_manifest, manifests()),
    "stage file": (fuzz_stage_file, stage_files()),
    "ply": (fuzz_cloud, ply_bytes().map(lambda b: (".ply", b))),
    "npz": (fuzz_cloud, npz_bytes().map(lambda b: (".npz", b))),
    "mesh": (fuzz_mesh, mesh_bytes()),
    "instruction": (fuzz_instruction, instructions.map(lambda t: (t,))),
    "cli flags": (fuzz_cli, argvs().map(lambda a: (a,))),
    "view args": (fuzz_view, view_argvs().map(lambda a: (a,))),
    "record": (fuzz_record, session_damage().map(lambda c: (c,))),
    "run flags": (fuzz_run, run_argvs().map(lambda a: (a,))),
}
TEST_EXAMPLES = {"manifest": 150, "stage file": 200, "ply": 300, "npz": 150, "mesh": 200, "instruction": 300,
                 "cli flags": 150, "view args": 150, "record": 60, "run flags": 150}
