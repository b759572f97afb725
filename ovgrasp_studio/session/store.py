"""The session store: one folder per session, the source of truth for every stage.

    <root>/index.sqlite            query index, rebuildable from the folders
    <root>/<id>/session.json       manifest (see manifest.py)
    <root>/<id>/stages/<stage>/    .npy arrays, .parquet tables, .png images, .json records
    <root>/<id>/annotations/       append-only corrections and notes, one JSON file each
    <root>/<id>/recording.rrd      derived from the stages, rebuilt at will

Only the process holding ``<id>/.lock`` (an fcntl lock, released by the OS if the process
dies) writes a session. Every file is written atomically; temp files left by a killed
writer are swept the next time the session is opened for writing.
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

from ovgrasp_studio import atomic, locks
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
    return InvalidInputError(
        f"{path} is unreadable or corrupt ({type(exc).__name__}: {exc})",
        hint="re-run the stage that wrote it (`ovgrasp-studio run --resume <session>`), "
        "or delete the session folder",
    )


class Session:
    """One session folder. Obtain it from SessionStore.create/open; close it (or use `with`)."""

    def __init__(self, store: "SessionStore", path: Path, manifest: dict, lock_fd: int | None):
        self.store = store
        self.path = path
        self.manifest = manifest
        self._lock_fd = lock_fd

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
        if status == "running" and not self.writable and not _is_locked(self.path):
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
        return self.path / "stages" / _check_name(stage)

    def file(self, stage: str, name: str) -> Path:
        return self.stage_dir(stage) / _check_name(name)

    def _writing(self) -> None:
        if not self.writable:
            raise OvgraspError(f"session {self.id} is open read-only", hint="open it with write=True")

    # --- the manifest -------------------------------------------------------------------
    def save_manifest(self) -> None:
        self._writing()
        self.manifest["updated"] = now_iso()
        atomic.write_json(self.path / MANIFEST, self.manifest)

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
        atomic.save_npy(path, array)
        return path

    def load_array(self, stage: str, name: str) -> np.ndarray:
        path = self._existing(stage, f"{name}.npy")
        try:
            return np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise _corrupt(path, exc) from None

    def save_npz(self, stage: str, name: str, **arrays: np.ndarray) -> Path:
        self._writing()
        path = self.file(stage, f"{name}.npz")
        atomic.save_npz(path, **arrays)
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
        atomic.write_json(path, obj)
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
        atomic.write_bytes(path, buf.getvalue())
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
        atomic.write_bytes(path, buf.getvalue().to_pybytes())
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
        folder = self.path / "annotations"
        folder.mkdir(exist_ok=True)
        number = len(list(folder.glob("[0-9]*.json"))) + 1
        path = folder / f"{number:04d}-{_check_name(kind)}.json"
        if path.exists():
            raise OvgraspError(f"annotation {path.name} already exists; refusing to overwrite it")
        atomic.write_json(path, {"kind": kind, "time": now_iso(), "reason": reason, "data": data})
        return path

    def annotations(self, kind: str | None = None) -> list[dict]:
        folder = self.path / "annotations"
        out = []
        for path in sorted(folder.glob("[0-9]*.json")) if folder.exists() else []:
            record = json.loads(path.read_text())
            if kind is None or record.get("kind") == kind:
                out.append(record | {"file": path.name})
        return out


def _is_locked(path: Path) -> bool:
    return locks.held(path / ".lock")


def _acquire_lock(path: Path, session_id: str) -> int:
    fd = locks.acquire(path / ".lock")
    if fd is None:
        holder = (path / ".lock").read_text(errors="replace")[:64].strip() or "?"
        raise SessionBusyError(
            f"session {session_id} is being written by another process (pid {holder})",
            hint="wait for it to finish, or open the session read-only",
        ) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, str(os.getpid()).encode(), 0)
    return fd


def _sweep_temp_files(path: Path) -> None:
    """Remove half-written temp files a killed writer left behind (we hold the lock)."""
    for tmp in path.rglob(".*.tmp-*"):
        tmp.unlink(missing_ok=True)


@dataclass(frozen=True)
class SessionSummary:
    id: str
    kind: str
    status: str
    created: str
    object: str | None
    instruction: str | None


class SessionStore:
    def __init__(self, root: str | os.PathLike | None = None):
        self.root = Path(root).resolve() if root is not None else sessions_dir()
        self.root.mkdir(parents=True, exist_ok=True)
        self.index = SessionIndex(self.root / "index.sqlite")

    def path_of(self, session_id: str) -> Path:
        return self.root / validate_session_id(session_id)

    def create(self, kind: str, inputs: dict, params: dict, label: str | None = None,
               session_id: str | None = None) -> Session:
        session_id = validate_session_id(session_id) if session_id else new_session_id(label or kind)
        path = self.path_of(session_id)
        try:
            path.mkdir(parents=True)
        except FileExistsError:
            raise OvgraspError(f"session {session_id} already exists", hint="pick another id") from None
        fd = _acquire_lock(path, session_id)
        session = Session(self, path, new_manifest(session_id, kind, inputs, params), fd)
        session.save_manifest()
        self.index.upsert(session.manifest)
        return session

    def open(self, session_id: str, *, write: bool = False) -> Session:
        path = self.path_of(session_id)
        if not (path / MANIFEST).exists():
            known = [p.name for p in self.root.iterdir() if (p / MANIFEST).exists()]
            close = difflib.get_close_matches(session_id, known, n=3, cutoff=0.5)
            raise NotFoundError(
                f"no session {session_id!r} in {self.root}",
                hint=(f"did you mean {', '.join(close)}? " if close else "")
                + "`ovgrasp-studio sessions list` shows the sessions",
            )
        fd = _acquire_lock(path, session_id) if write else None
        try:
            manifest = self._read_manifest(path)
            if fd is not None:
                _sweep_temp_files(path)
        except BaseException:
            if fd is not None:
                os.close(fd)
            raise
        return Session(self, path, manifest, fd)

    @staticmethod
    def _read_manifest(path: Path) -> dict:
        where = str(path / MANIFEST)
        try:
            data = json.loads((path / MANIFEST).read_text())
        except (ValueError, OSError) as exc:
            raise InvalidInputError(
                f"{where} is corrupt ({exc})",
                hint="the stage files are intact; delete the session folder or restore session.json",
            ) from None
        return check_manifest(data, where)

    def delete(self, session_id: str) -> None:
        path = self.path_of(session_id)
        fd = _acquire_lock(path, session_id)
        try:
            shutil.rmtree(path)
        finally:
            os.close(fd)
        self.index.remove(session_id)

    # --- listing ---------------------------------------------------------------------
    def _folders(self) -> list[Path]:
        return sorted(p for p in self.root.iterdir() if p.is_dir() and (p / MANIFEST).exists())

    def rebuild_index(self) -> int:
        manifests = []
        for folder in self._folders():
            try:
                manifest = self._read_manifest(folder)
            except InvalidInputError:
                continue  # a corrupt session stays on disk but out of the index
            manifests.append((manifest, _candidate_rows(folder, manifest)))
        self.index.rebuild(manifests)
        return len(manifests)

    def list(self) -> list[SessionSummary]:
        on_disk = {p.name for p in self._folders()}
        if not self.index.is_healthy() or {r["id"] for r in self.index.sessions()} != on_disk:
            self.rebuild_index()
        out = []
        for row in self.index.sessions():
            status = row["status"]
            if status == "running" and not _is_locked(self.root / row["id"]):
                status = "interrupted"
            out.append(SessionSummary(row["id"], row["kind"], status, row["created"], row["object"], row["instruction"]))
        return out


def _candidate_rows(folder: Path, manifest: dict) -> list[dict] | None:
    """Per-candidate rows for the index, from the file the pipeline's manifest points at."""
    rel = manifest.get("index_candidates")
    if not rel or not (folder / rel).exists():
        return None
    return json.loads((folder / rel).read_text())
