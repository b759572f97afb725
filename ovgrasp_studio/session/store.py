"""The session store: one folder per session, the source of truth for every stage.

    <root>/index.sqlite            query index, rebuildable from the folders
    <root>/<id>/session.json       manifest (see manifest.py)
    <root>/<id>/stages/<stage>/    .npy arrays, .parquet tables, .png images, .json records
    <root>/<id>/annotations/       append-only corrections and notes, one JSON file each
    <root>/<id>/recording.rrd      derived from the stages, rebuilt at will

Only the process holding ``<id>/.lock`` (an fcntl lock, released by the OS if the process
dies) writes a session. Every file is written atomically; temp files left by a killed
writer (its pid is in the name and dead) are swept the next time the session is opened for
writing. No path below the store root may go through a symbolic link (safepath): a session
folder received from someone else cannot redirect a read or a write outside the store.

A session whose manifest cannot be read or trusted is left on disk, kept out of the index,
and reported by ``listing()`` with the reason; it never breaks a listing of the others.
"""

from __future__ import annotations

import difflib
import fcntl
import io
import json
import os
import shutil
import time
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ovgrasp_studio import atomic, locks, safepath
from ovgrasp_studio.errors import InvalidInputError, NotFoundError, OvgraspError
from ovgrasp_studio.paths import sessions_dir
from ovgrasp_studio.session.ids import new_session_id, validate_session_id
from ovgrasp_studio.session.index import SessionIndex
from ovgrasp_studio.session.manifest import check_manifest, new_manifest, now_iso

MANIFEST = "session.json"
_NAME_OK = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.@")


class SessionBusyError(OvgraspError):
    """Another process holds the session's write lock."""


def _check_name(name: str) -> str:
    if not name or not set(name) <= _NAME_OK or name.startswith(".") or ".." in name:
        raise InvalidInputError(f"invalid stage or file name {name!r}")
    return name


def _corrupt(path: Path, exc: Exception) -> InvalidInputError:
    # not `run --resume`: the manifest still calls the stage complete, so resuming keeps the file
    return InvalidInputError(
        f"{path} is unreadable or corrupt ({type(exc).__name__}: {exc})",
        hint="restore the file from a copy of the session, or start a new run with the same inputs "
        "and delete this session",
    )


class Session:
    """One session folder. Obtain it from SessionStore.create/open; close it (or use `with`)."""

    def __init__(self, store: "SessionStore", path: Path, manifest: dict, lock_fd: int | None):
        self.store = store
        self.path = path
        self.manifest = manifest
        self._lock_fd = lock_fd
        # opened for writing while the manifest said "running": its writer died (we got the lock)
        self._found_interrupted = lock_fd is not None and manifest.get("status") == "running"

    # --- identity and state -------------------------------------------------------------
    @property
    def id(self) -> str:
        return self.manifest["id"]

    @property
    def writable(self) -> bool:
        return self._lock_fd is not None

    @property
    def status(self) -> str:
        """"complete", "failed", "running" (a live writer) or "interrupted" (a dead one)."""
        status = self.manifest["status"]
        if status == "running" and (self._found_interrupted if self.writable else not _is_locked(self.path)):
            return "interrupted"
        return status

    def stage_status(self, stage: str) -> str | None:
        record = self.manifest["stages"].get(stage)
        return None if record is None else record["status"]

    def stage_is_current(self, stage: str, input_hash: str) -> bool:
        record = self.manifest["stages"].get(stage)
        return bool(record) and record["status"] == "complete" and record.get("input_hash") == input_hash

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._lock_fd is not None:
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    # --- paths ------------------------------------------------------------------------
    def stage_dir(self, stage: str) -> Path:
        return self.inside(self.path / "stages" / _check_name(stage))

    def file(self, stage: str, name: str) -> Path:
        return self.inside(self.stage_dir(stage) / _check_name(name))

    def inside(self, path: Path) -> Path:
        """``path`` (below this session) once no folder or file on the way is a symbolic link."""
        return safepath.inside(self.store.root, path)

    def _writing(self) -> None:
        if not self.writable:
            raise OvgraspError(f"session {self.id} is open read-only", hint="open it with write=True")

    # --- the manifest -------------------------------------------------------------------
    def save_manifest(self) -> None:
        self._writing()
        self._found_interrupted = False          # what we save is our own state from here on
        self.manifest["updated"] = now_iso()
        atomic.write_json(self.path / MANIFEST, self.manifest, root=self.store.root)

    @contextmanager
    def stage(self, name: str, *, input_hash: str = "", params: dict | None = None) -> Iterator[dict]:
        """Record a stage: running → complete (with timing) or failed (with the error).

        Yields the stage record; files saved meanwhile are listed as its outputs.
        """
        self._writing()
        record = {
            "status": "running", "started": now_iso(), "finished": None, "duration_ms": None,
            "input_hash": input_hash, "params": params or {}, "outputs": [], "error": None,
        }
        self.manifest["stages"][_check_name(name)] = record
        self.save_manifest()
        t0 = time.perf_counter()
        try:
            yield record
        except BaseException as exc:
            record.update(status="failed", error=f"{type(exc).__name__}: {exc}")
            raise
        else:
            record["status"] = "complete"
        finally:
            record["finished"] = now_iso()
            record["duration_ms"] = round((time.perf_counter() - t0) * 1e3, 3)
            record["outputs"] = sorted(
                str(p.relative_to(self.path)) for p in self.stage_dir(name).glob("*") if not p.name.startswith(".")
            ) if self.stage_dir(name).exists() else []
            self.save_manifest()

    def finish(self, status: str = "complete", candidates: list[dict] | None = None) -> None:
        self._writing()
        self.manifest["status"] = status
        self.save_manifest()
        self.store.index.upsert(self.manifest, candidates)

    # --- typed files ----------------------------------------------------------------------
    def save_array(self, stage: str, name: str, array: np.ndarray) -> Path:
        self._writing()
        path = self.file(stage, f"{name}.npy")
        atomic.save_npy(path, array, root=self.store.root)
        return path

    def load_array(self, stage: str, name: str) -> np.ndarray:
        path = self._existing(stage, f"{name}.npy")
        try:
            return atomic.load_npy(path)
        except (ValueError, OSError, EOFError) as exc:
            raise _corrupt(path, exc) from None

    def save_npz(self, stage: str, name: str, **arrays: np.ndarray) -> Path:
        self._writing()
        path = self.file(stage, f"{name}.npz")
        atomic.save_npz(path, root=self.store.root, **arrays)
        return path

    def load_npz(self, stage: str, name: str) -> dict[str, np.ndarray]:
        path = self._existing(stage, f"{name}.npz")
        try:
            return atomic.load_npz(path)
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
            raise _corrupt(path, exc) from None

    def has(self, stage: str, name: str) -> bool:
        return self.file(stage, name).exists()

    def save_json(self, stage: str, name: str, obj) -> Path:
        self._writing()
        path = self.file(stage, f"{name}.json")
        atomic.write_json(path, obj, root=self.store.root)
        return path

    def load_json(self, stage: str, name: str):
        path = self._existing(stage, f"{name}.json")
        try:
            return json.loads(path.read_text())
        except (ValueError, OSError) as exc:
            raise _corrupt(path, exc) from None

    def save_png(self, stage: str, name: str, image: np.ndarray) -> Path:
        from PIL import Image

        self._writing()
        image = np.asarray(image)
        if image.dtype == bool:
            image = image.astype(np.uint8) * 255
        if image.dtype != np.uint8:
            raise InvalidInputError(f"PNG {name}: expected uint8 or bool pixels, got {image.dtype}")
        buf = io.BytesIO()
        Image.fromarray(image).save(buf, format="PNG")
        path = self.file(stage, f"{name}.png")
        atomic.write_bytes(path, buf.getvalue(), root=self.store.root)
        return path

    def load_png(self, stage: str, name: str) -> np.ndarray:
        from PIL import Image

        path = self._existing(stage, f"{name}.png")
        try:
            with Image.open(path) as im:
                return np.asarray(im)
        except (OSError, ValueError) as exc:
            raise _corrupt(path, exc) from None

    def save_table(self, stage: str, name: str, columns: dict[str, np.ndarray | list]) -> Path:
        import pyarrow as pa
        import pyarrow.parquet as pq

        self._writing()
        table = pa.table({k: np.asarray(v) if not isinstance(v, list) else v for k, v in columns.items()})
        buf = pa.BufferOutputStream()
        pq.write_table(table, buf)
        path = self.file(stage, f"{name}.parquet")
        atomic.write_bytes(path, buf.getvalue().to_pybytes(), root=self.store.root)
        return path

    def load_table(self, stage: str, name: str) -> dict[str, np.ndarray]:
        import pyarrow.parquet as pq

        path = self._existing(stage, f"{name}.parquet")
        try:
            table = pq.read_table(path)
        except Exception as exc:  # pyarrow raises its own zoo of error types
            raise _corrupt(path, exc) from None
        return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}

    def _existing(self, stage: str, name: str) -> Path:
        path = self.file(stage, name)
        if not path.exists():
            raise NotFoundError(
                f"session {self.id} has no {stage}/{name}",
                hint=f"stage {stage!r} status: {self.stage_status(stage) or 'never run'}",
            )
        return path

    # --- annotations (append-only) --------------------------------------------------------------
    def add_annotation(self, kind: str, data: dict, reason: str = "") -> Path:
        """Append one annotation; earlier ones are never rewritten."""
        self._writing()
        folder = self.inside(self.path / "annotations")
        number = len(list(folder.glob("[0-9]*.json"))) + 1 if folder.is_dir() else 1
        path = folder / f"{number:04d}-{_check_name(kind)}.json"
        if os.path.lexists(path):
            raise OvgraspError(f"annotation {path.name} already exists; refusing to overwrite it")
        atomic.write_json(path, {"kind": kind, "time": now_iso(), "reason": reason, "data": data},
                          root=self.store.root)
        return path

    def annotations(self, kind: str | None = None) -> list[dict]:
        folder = self.inside(self.path / "annotations")
        out = []
        for path in sorted(folder.glob("[0-9]*.json")) if folder.is_dir() else []:
            try:
                record = json.loads(self.inside(path).read_text())
            except (ValueError, OSError) as exc:
                raise _corrupt(path, exc) from None
            if not isinstance(record, dict):
                raise _corrupt(path, ValueError("an annotation is a JSON object"))
            if kind is None or record.get("kind") == kind:
                out.append(record | {"file": path.name})
        return out


def _is_locked(path: Path) -> bool:
    return locks.held(path / ".lock")


def _acquire_lock(path: Path, session_id: str) -> int:
    """The session's write lock; the lock file is never written (locks.py)."""
    fd = locks.acquire(path / ".lock")
    if fd is None:
        pid = locks.holder(path / ".lock")
        raise SessionBusyError(
            f"session {session_id} is being written by another process" + (f" (pid {pid})" if pid else ""),
            hint="wait for it to finish, or open the session read-only",
        ) from None
    return fd


@dataclass(frozen=True)
class SessionSummary:
    id: str
    kind: str
    status: str
    created: str
    object: str | None
    instruction: str | None


@dataclass(frozen=True)
class SessionProblem:
    """A session folder left out of the index, and why (corrupt, hostile, from another version)."""
    id: str
    reason: str


def _stamp(folder: Path) -> str:
    """What changes when a left-out session's manifest is fixed (its mtime and size)."""
    try:
        st = os.stat(folder / MANIFEST)
    except OSError:
        return ""
    return f"{st.st_mtime_ns}:{st.st_size}"


class SessionStore:
    def __init__(self, root: str | os.PathLike | None = None):
        # not created here: a mistyped --store must not leave a new folder behind; the first
        # session creates it
        self.root = Path(root).resolve() if root is not None else sessions_dir()
        self.index = SessionIndex(self.root / "index.sqlite")

    def _require_root(self) -> None:
        if not self.root.is_dir():
            raise NotFoundError(f"no session store at {self.root}",
                                hint="check --store (or $OVGRASP_SESSIONS); a store is made by the first "
                                     "`ovgrasp-studio run` or `observe` into it")

    def path_of(self, session_id: str) -> Path:
        return self.root / validate_session_id(session_id)

    def _folder(self, session_id: str) -> Path:
        """The session's folder, refused if it is a symbolic link (it would lead out of the store)."""
        return safepath.inside(self.root, self.path_of(session_id))

    def create(self, kind: str, inputs: dict, params: dict, label: str | None = None,
               session_id: str | None = None) -> Session:
        session_id = validate_session_id(session_id) if session_id else new_session_id(label or kind)
        path = self.path_of(session_id)
        # checked before the folder exists: a value the index cannot hold fails here, not later
        manifest = check_manifest(new_manifest(session_id, kind, inputs, params), f"new session {session_id}")
        try:
            path.mkdir(parents=True)
        except FileExistsError:
            raise OvgraspError(f"session {session_id} already exists", hint="pick another id") from None
        fd = _acquire_lock(path, session_id)
        session = Session(self, path, manifest, fd)
        session.save_manifest()
        self.index.upsert(session.manifest)
        return session

    def open(self, session_id: str, *, write: bool = False) -> Session:
        path = self._folder(session_id)
        if not (path / MANIFEST).exists():
            known = [p.name for p in self.root.iterdir() if (p / MANIFEST).exists()] if self.root.is_dir() else []
            close = difflib.get_close_matches(session_id, known, n=3, cutoff=0.8)
            raise NotFoundError(
                f"no session {session_id!r} in {self.root}",
                hint=(f"did you mean {', '.join(close)}? " if close else "")
                + "`ovgrasp-studio sessions list` shows the sessions",
            )
        fd = _acquire_lock(path, session_id) if write else None
        try:
            manifest = self._read_manifest(path)
            if fd is not None:
                atomic.sweep_stale_temps(path)
        except BaseException:
            if fd is not None:
                os.close(fd)
            raise
        return Session(self, path, manifest, fd)

    def _read_manifest(self, path: Path) -> dict:
        where = str(path / MANIFEST)
        try:
            text = safepath.inside(self.root, path / MANIFEST).read_text()
            data = json.loads(text)
        except (ValueError, OSError) as exc:
            raise InvalidInputError(
                f"{where} is corrupt ({exc})",
                hint="the stage files are intact; delete the session folder or restore session.json",
            ) from None
        manifest = check_manifest(data, where)
        if manifest["id"] != path.name:
            raise InvalidInputError(f"{where} belongs to session {manifest['id']!r}, not {path.name!r}",
                                    hint="a session folder is named by its id: rename the folder back")
        return manifest

    def delete(self, session_id: str) -> None:
        path = self._folder(session_id)
        if not (path / MANIFEST).exists():
            raise NotFoundError(f"no session {session_id!r} in {self.root}",
                                hint="`ovgrasp-studio sessions list` shows the sessions")
        fd = _acquire_lock(path, session_id)
        try:
            shutil.rmtree(path)
        finally:
            os.close(fd)
        self.index.remove(session_id)

    # --- listing ---------------------------------------------------------------------
    def _folders(self) -> dict[str, Path]:
        return {p.name: p for p in sorted(self.root.iterdir()) if p.is_dir() and (p / MANIFEST).exists()}

    def _entry(self, folder: Path) -> tuple[dict, list[dict] | None] | SessionProblem:
        """What the index holds for one folder: its manifest and candidate rows, or the problem."""
        try:
            validate_session_id(folder.name)
            manifest = self._read_manifest(safepath.inside(self.root, folder))
            return manifest, _candidate_rows(self.root, folder, manifest)
        except OvgraspError as exc:
            return SessionProblem(folder.name, exc.message)

    def rebuild_index(self) -> int:
        self._require_root()
        manifests, problems = [], []
        for folder in self._folders().values():
            entry = self._entry(folder)
            if isinstance(entry, SessionProblem):
                problems.append((entry.id, entry.reason, _stamp(folder)))
            else:
                manifests.append(entry)
        self.index.rebuild(manifests, problems)
        return len(manifests)

    def _refresh_index(self, on_disk: dict[str, Path]) -> None:
        """Bring the index up to the folders one session at a time: new ones added, removed ones
        dropped, a left-out one re-read only when its manifest changed (no full rebuild per listing)."""
        indexed = {r["id"] for r in self.index.sessions()}
        left_out = {r["id"]: r["stamp"] for r in self.index.problems()}
        for gone in (indexed | set(left_out)) - set(on_disk):
            self.index.remove(gone)
        for sid, folder in on_disk.items():
            if sid in indexed or left_out.get(sid, None) == _stamp(folder):
                continue
            entry = self._entry(folder)
            if isinstance(entry, SessionProblem):
                self.index.set_problem(entry.id, entry.reason, _stamp(folder))
            else:
                self.index.upsert(*entry)

    def listing(self) -> tuple[list[SessionSummary], list[SessionProblem]]:
        """Every session, and every folder left out of the index with the reason."""
        self._require_root()
        on_disk = self._folders()
        if self.index.is_healthy():
            self._refresh_index(on_disk)
        else:
            self.rebuild_index()
        out = []
        for row in self.index.sessions():
            status = row["status"]
            if status == "running" and not _is_locked(self.root / row["id"]):
                status = self._status_on_disk(row["id"])
            out.append(SessionSummary(row["id"], row["kind"], status, row["created"], row["object"], row["instruction"]))
        problems = [SessionProblem(r["id"], r["reason"]) for r in self.index.problems()]
        return out, problems

    def list(self) -> list[SessionSummary]:
        return self.listing()[0]

    def _status_on_disk(self, session_id: str) -> str:
        """A "running" row whose writer is gone: the manifest decides (a rebuild that raced a
        finishing run may hold its older status); still running there means interrupted."""
        try:
            status = self._read_manifest(self._folder(session_id))["status"]
        except OvgraspError:
            return "interrupted"
        return "interrupted" if status == "running" else status


_CANDIDATE_TYPES = {"idx": (int,), "score_final": (int, float), "score_sem": (int, float),
                    "score_geo": (int, float), "success": (bool, int), "reason": (str,), "failure_type": (str,)}


def _candidate_rows(root: Path, folder: Path, manifest: dict) -> list[dict] | None:
    """Per-candidate rows for the index, from the file the pipeline's manifest points at."""
    rel = manifest.get("index_candidates")
    if not rel:
        return None
    path = safepath.inside(root, folder / rel)   # check_manifest made it relative and without '..'
    if not path.exists():
        return None
    try:
        rows = json.loads(path.read_text())
    except (ValueError, OSError) as exc:
        raise _corrupt(path, exc) from None
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise InvalidInputError(f"{path}: candidate rows are not a list of objects")
    for i, row in enumerate(rows):
        for key, types in _CANDIDATE_TYPES.items():
            value = row.get(key)
            bad_int = isinstance(value, int) and not -2**63 <= value < 2**63
            if value is not None and (not isinstance(value, types) or bad_int):
                raise InvalidInputError(f"{path}: candidate row {i} has {key} = {value!r:.40}")
    return rows
