"""sessions/index.sqlite: a query index over the session folders, never the source of truth.

One row per session and one per candidate grasp. It is rebuilt from the folders whenever it
is missing, corrupt or from another schema, so deleting it loses nothing.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from ovgrasp_studio import atomic
from ovgrasp_studio.errors import InvalidInputError

INDEX_SCHEMA = 2          # 2: the problems table (sessions left out of the index, and why)

_DDL = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS sessions (
    id TEXT PRIMARY KEY, kind TEXT, status TEXT, created TEXT, updated TEXT,
    object TEXT, category TEXT, instruction TEXT, seed INTEGER
);
CREATE TABLE IF NOT EXISTS candidates (
    session_id TEXT, idx INTEGER, score_final REAL, score_sem REAL, score_geo REAL,
    success INTEGER, reason TEXT, failure_type TEXT,
    PRIMARY KEY (session_id, idx)
);
CREATE TABLE IF NOT EXISTS problems (id TEXT PRIMARY KEY, reason TEXT, stamp TEXT);
"""

CANDIDATE_COLUMNS = ("idx", "score_final", "score_sem", "score_geo", "success", "reason", "failure_type")


def session_row(manifest: dict) -> tuple:
    inputs = manifest.get("inputs", {})
    obj = inputs.get("object")
    return (
        manifest["id"], manifest.get("kind"), manifest.get("status"), manifest.get("created"),
        manifest.get("updated"), obj, obj.split("/")[0] if isinstance(obj, str) and "/" in obj else inputs.get("category"),
        inputs.get("instruction"), inputs.get("seed"),
    )


class SessionIndex:
    def __init__(self, path: Path):
        self.path = Path(path)

    def _connect(self) -> sqlite3.Connection:
        if self.path.is_symlink():
            raise InvalidInputError(f"{self.path} is a symbolic link; refusing to write through it",
                                    hint="delete it: the index is rebuilt from the session folders")
        con = sqlite3.connect(self.path, timeout=30)
        con.executescript(_DDL)
        return con

    def is_healthy(self) -> bool:
        if not self.path.exists() or self.path.is_symlink():
            return False
        try:
            con = sqlite3.connect(self.path, timeout=30)
            try:
                row = con.execute("SELECT value FROM meta WHERE key = 'schema'").fetchone()
                con.execute("SELECT count(*) FROM sessions").fetchone()
            finally:
                con.close()
        except sqlite3.DatabaseError:
            return False
        return row is not None and row[0] == str(INDEX_SCHEMA)

    def upsert(self, manifest: dict, candidates: list[dict] | None = None) -> None:
        con = self._connect()
        try:
            with con:
                con.execute("INSERT OR REPLACE INTO sessions VALUES (?,?,?,?,?,?,?,?,?)", session_row(manifest))
                con.execute("DELETE FROM problems WHERE id = ?", (manifest["id"],))
                if candidates is not None:
                    con.execute("DELETE FROM candidates WHERE session_id = ?", (manifest["id"],))
                    con.executemany(
                        "INSERT INTO candidates VALUES (?,?,?,?,?,?,?,?)",
                        [(manifest["id"], *(c.get(k) for k in CANDIDATE_COLUMNS)) for c in candidates],
                    )
        finally:
            con.close()

    def remove(self, session_id: str) -> None:
        con = self._connect()
        try:
            with con:
                con.execute("DELETE FROM sessions WHERE id = ?", (session_id,))
                con.execute("DELETE FROM candidates WHERE session_id = ?", (session_id,))
                con.execute("DELETE FROM problems WHERE id = ?", (session_id,))
        finally:
            con.close()

    def set_problem(self, session_id: str, reason: str, stamp: str) -> None:
        """Record a session left out of the index (``stamp``: its manifest's mtime and size)."""
        con = self._connect()
        try:
            with con:
                con.execute("DELETE FROM sessions WHERE id = ?", (session_id,))
                con.execute("DELETE FROM candidates WHERE session_id = ?", (session_id,))
                con.execute("INSERT OR REPLACE INTO problems VALUES (?,?,?)", (session_id, reason, stamp))
        finally:
            con.close()

    def problems(self) -> list[dict]:
        con = self._connect()
        con.row_factory = sqlite3.Row
        try:
            return [dict(r) for r in con.execute("SELECT * FROM problems ORDER BY id")]
        finally:
            con.close()

    def rebuild(self, manifests: list[tuple[dict, list[dict] | None]],
                problems: list[tuple[str, str, str]] = ()) -> None:
        """Write a fresh index beside the old one, then swap it in atomically (a failed rebuild
        removes its temp file)."""
        tmp = atomic.create_temp(self.path)
        try:
            con = sqlite3.connect(tmp)
            try:
                with con:
                    con.executescript(_DDL)
                    con.execute("INSERT INTO meta VALUES ('schema', ?)", (str(INDEX_SCHEMA),))
                    for manifest, candidates in manifests:
                        con.execute("INSERT OR REPLACE INTO sessions VALUES (?,?,?,?,?,?,?,?,?)", session_row(manifest))
                        for c in candidates or []:
                            con.execute(
                                "INSERT OR REPLACE INTO candidates VALUES (?,?,?,?,?,?,?,?)",
                                (manifest["id"], *(c.get(k) for k in CANDIDATE_COLUMNS)),
                            )
                    con.executemany("INSERT OR REPLACE INTO problems VALUES (?,?,?)", problems)
            finally:
                con.close()
            atomic.commit(tmp, self.path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    def sessions(self, *, kind: str | None = None, category: str | None = None) -> list[dict]:
        con = self._connect()
        con.row_factory = sqlite3.Row
        try:
            query, args = "SELECT * FROM sessions WHERE 1=1", []
            if kind:
                query, args = query + " AND kind = ?", args + [kind]
            if category:
                query, args = query + " AND category = ?", args + [category]
            return [dict(r) for r in con.execute(query + " ORDER BY id", args)]
        finally:
            con.close()

    def candidates(self, session_id: str) -> list[dict]:
        con = self._connect()
        con.row_factory = sqlite3.Row
        try:
            rows = con.execute("SELECT * FROM candidates WHERE session_id = ? ORDER BY idx", (session_id,))
            return [dict(r) for r in rows]
        finally:
            con.close()
