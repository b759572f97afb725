"""sessions/index.sqlite: a query index over the session folders, never the source of truth.

One row per session, one per candidate grasp, and one per (session, parameter set) verdict
taken from the manifest's ``index_summary`` (what the writer of a session says a browser may
sort and filter by: the asked part, and per parameter set g*, its scores, its failure type).
The store knows no stage: it copies those plain fields, dropping any of the wrong type. It is
rebuilt from the folders whenever it is missing, corrupt or from another schema, so deleting
it loses nothing.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from ovgrasp_studio import atomic
from ovgrasp_studio.errors import InvalidInputError

INDEX_SCHEMA = 3          # 2: the problems table (sessions left out of the index, and why); 3: part, verdicts

_DDL = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS sessions (
    id TEXT PRIMARY KEY, kind TEXT, status TEXT, created TEXT, updated TEXT,
    object TEXT, category TEXT, instruction TEXT, seed INTEGER, part TEXT, candidates INTEGER
);
CREATE TABLE IF NOT EXISTS verdicts (
    session_id TEXT, parameter_set TEXT, best INTEGER, failure_type TEXT, held INTEGER, on_part INTEGER,
    strict INTEGER, words TEXT, score_final REAL, score_sem REAL, score_geo REAL, target_size INTEGER,
    tau_s REAL, delta REAL, r_grip REAL, w_sem REAL,
    PRIMARY KEY (session_id, parameter_set)
);
CREATE TABLE IF NOT EXISTS candidates (
    session_id TEXT, idx INTEGER, score_final REAL, score_sem REAL, score_geo REAL,
    success INTEGER, reason TEXT, failure_type TEXT,
    PRIMARY KEY (session_id, idx)
);
CREATE TABLE IF NOT EXISTS problems (id TEXT PRIMARY KEY, reason TEXT, stamp TEXT);
"""

CANDIDATE_COLUMNS = ("idx", "score_final", "score_sem", "score_geo", "success", "reason", "failure_type")
# index_summary["verdicts"][parameter set] fields and the types the index keeps (anything else: NULL)
VERDICT_COLUMNS = {"best": int, "failure_type": str, "held": bool, "on_part": bool, "strict": bool, "words": str,
                   "score_final": float, "score_sem": float, "score_geo": float, "target_size": int,
                   "tau_s": float, "delta": float, "r_grip": float, "w_sem": float}
SESSION_COLUMNS = ("id", "kind", "status", "created", "updated", "object", "category", "instruction", "seed",
                   "part", "candidates")
AS_RUN = "as run"        # the parameter set a session ran with (the others are its named variants)


def _plain(value, kind):
    """``value`` if it is a finite value of ``kind`` that SQLite holds as is, else None."""
    if kind is bool:
        return int(value) if isinstance(value, bool) else None
    if kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool) and -2**63 <= value < 2**63
        return value if ok else None
    if kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) < float("inf")
        return float(value) if ok else None
    return value[:500] if isinstance(value, str) else None


def _summary(manifest: dict) -> dict:
    summary = manifest.get("index_summary")
    return summary if isinstance(summary, dict) else {}


def session_row(manifest: dict) -> tuple:
    inputs = manifest.get("inputs", {})
    obj = inputs.get("object")
    summary = _summary(manifest)
    return (
        manifest["id"], manifest.get("kind"), manifest.get("status"), manifest.get("created"),
        manifest.get("updated"), obj, obj.split("/")[0] if isinstance(obj, str) and "/" in obj else inputs.get("category"),
        inputs.get("instruction"), inputs.get("seed"), _plain(summary.get("part"), str),
        _plain(summary.get("candidates"), int),
    )


def verdict_rows(manifest: dict) -> list[tuple]:
    """(session, parameter set, *VERDICT_COLUMNS) per parameter set of the manifest's index_summary."""
    verdicts = _summary(manifest).get("verdicts")
    if not isinstance(verdicts, dict):
        return []
    return [(manifest["id"], name[:200], *(_plain(v.get(k), kind) for k, kind in VERDICT_COLUMNS.items()))
            for name, v in verdicts.items() if isinstance(name, str) and isinstance(v, dict)]


_SESSION_INSERT = f"INSERT OR REPLACE INTO sessions VALUES ({','.join('?' * len(SESSION_COLUMNS))})"
_VERDICT_INSERT = f"INSERT OR REPLACE INTO verdicts VALUES ({','.join('?' * (2 + len(VERDICT_COLUMNS)))})"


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
                con.execute(_SESSION_INSERT, session_row(manifest))
                con.execute("DELETE FROM problems WHERE id = ?", (manifest["id"],))
                con.execute("DELETE FROM verdicts WHERE session_id = ?", (manifest["id"],))
                con.executemany(_VERDICT_INSERT, verdict_rows(manifest))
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
                con.execute("DELETE FROM verdicts WHERE session_id = ?", (session_id,))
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
                con.execute("DELETE FROM verdicts WHERE session_id = ?", (session_id,))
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
                        con.execute(_SESSION_INSERT, session_row(manifest))
                        con.executemany(_VERDICT_INSERT, verdict_rows(manifest))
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

    # --- browsing (the studio's sample grid): filter, sort and page in SQL -----------------
    def browse(self, *, parameter_set: str = AS_RUN, where: dict | None = None, exclude: dict | None = None,
               text: str | None = None, ids=None, lacking: bool = False, sort: str = "created",
               descending: bool = True, limit: int = 50, offset: int = 0) -> tuple[list[dict], int]:
        """One page of sessions joined with their verdict at ``parameter_set``, and how many match.

        ``where`` / ``exclude``: {column: value or list of values} kept / left out (a NULL is
        neither); ``text``: a case-insensitive substring of the id, object or instruction;
        ``ids``: only these sessions; ``lacking``: only those without a verdict at the set. Rows
        lacking one carry NULLs and sort last.
        """
        if sort not in BROWSE_COLUMNS:
            raise InvalidInputError(f"cannot sort by {sort!r}", hint=f"one of {', '.join(BROWSE_COLUMNS)}")
        clauses, args = [], [parameter_set]
        for rules, negate in ((where or {}, False), (exclude or {}, True)):
            for column, value in rules.items():
                if column not in BROWSE_COLUMNS:
                    raise InvalidInputError(f"cannot filter by {column!r}", hint=f"one of {', '.join(BROWSE_COLUMNS)}")
                values = list(value) if isinstance(value, (list, tuple, set)) else [value]
                marks = ",".join("?" * len(values))
                clauses.append(f"{BROWSE_COLUMNS[column]} {'NOT IN' if negate else 'IN'} ({marks})")
                args += values
        if lacking:
            clauses.append("v.session_id IS NULL")
        if text:
            clauses.append("(instr(lower(s.id), ?) OR instr(lower(coalesce(s.object, '')), ?) "
                           "OR instr(lower(coalesce(s.instruction, '')), ?))")
            args += [text.lower()] * 3
        con = self._connect()
        con.row_factory = sqlite3.Row
        try:
            body = (f"FROM {_sessions_of(con, ids)} LEFT JOIN verdicts v ON v.session_id = s.id "
                    "AND v.parameter_set = ?" + (" WHERE " + " AND ".join(clauses) if clauses else ""))
            total = con.execute(f"SELECT count(*) {body}", args).fetchone()[0]
            column = BROWSE_COLUMNS[sort]
            order = f"({column} IS NULL), {column} {'DESC' if descending else 'ASC'}, s.id"
            rows = con.execute(f"SELECT s.*, v.* {body} ORDER BY {order} LIMIT ? OFFSET ?",
                               args + [max(int(limit), 0), max(int(offset), 0)])
            return [dict(r) | {"id": r["id"], "parameter_set": parameter_set} for r in rows], int(total)
        finally:
            con.close()

    def distinct(self, column: str, *, ids=None) -> list:
        """The values ``column`` takes over the indexed sessions (or ``ids``), sorted, NULL left out."""
        if column not in BROWSE_COLUMNS:
            raise InvalidInputError(f"no column {column!r}", hint=f"one of {', '.join(BROWSE_COLUMNS)}")
        con = self._connect()
        try:
            rows = con.execute(f"SELECT DISTINCT {BROWSE_COLUMNS[column]} AS c FROM {_sessions_of(con, ids)} "
                               f"LEFT JOIN verdicts v ON v.session_id = s.id "
                               f"WHERE {BROWSE_COLUMNS[column]} IS NOT NULL ORDER BY c").fetchall()
            return [r[0] for r in rows]
        finally:
            con.close()


# what browse() may sort and filter by (a fixed map: no caller's text reaches the SQL)
BROWSE_COLUMNS = {"id": "s.id", "kind": "s.kind", "status": "s.status", "created": "s.created", "object": "s.object",
                  "category": "s.category", "instruction": "s.instruction", "part": "s.part",
                  "candidates": "s.candidates", "parameter_set": "v.parameter_set"} | {
    k: f"v.{k}" for k in VERDICT_COLUMNS}


def _sessions_of(con: sqlite3.Connection, ids) -> str:
    """The FROM clause of the sessions table as ``s``: all of it, or only ``ids`` (a temp table
    of this connection, so any number of ids binds)."""
    if ids is None:
        return "sessions s"
    con.execute("CREATE TEMP TABLE IF NOT EXISTS pick (id TEXT PRIMARY KEY)")
    con.execute("DELETE FROM pick")
    con.executemany("INSERT OR IGNORE INTO pick VALUES (?)", [(str(i),) for i in ids])
    return "pick p JOIN sessions s ON s.id = p.id"
