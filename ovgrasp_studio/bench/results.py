"""The results folder (layout in bench.schema): create or resume a run, record trials, read it back.

A run holds a lock file while it writes (``.lock``, flock): a second ``bench run`` on the same
folder gets a clear error, and a run.json that says "running" while nobody holds the lock
belongs to an interrupted run. Resuming re-runs only the trials without an "ok" record (those
that errored, or never finished), and each trial id has one file, so nothing is counted twice.

A folder is resumed only by the configuration that made it: another one (fewer categories or
trials too) is refused, so a careless command never shrinks or rewrites a finished run; and
the default folder is a new one (``new_out``), never the committed results.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from ovgrasp_studio import locks
from ovgrasp_studio.atomic import write_json
from ovgrasp_studio.bench.schema import RUN_FILE, SCHEMA, TRIALS_DIR, read_json
from ovgrasp_studio.bench.suite import GRID_KINDS, BenchConfig, Trial, build_trials
from ovgrasp_studio.errors import InvalidInputError, NotFoundError, OvgraspError

LOCK_FILE = ".lock"
RUNS_DIR = Path("runs")                  # where runs go without --out (ignored by git)


def new_out(now: float | None = None) -> Path:
    """A results folder no run has used yet: runs/bench-<UTC time>[-n]."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(now if now is not None else time.time()))
    path, n = RUNS_DIR / f"bench-{stamp}", 1
    while path.exists():
        n += 1
        path = RUNS_DIR / f"bench-{stamp}-{n}"
    return path


class RunIncompleteError(OvgraspError):
    """A run that was interrupted (or is still running) is read as if it were finished."""


def _trial_file(path: Path, trial_id: str) -> Path:
    if not trial_id or "/" in trial_id or trial_id.startswith("."):
        raise InvalidInputError(f"bad trial id {trial_id!r}")
    return path / TRIALS_DIR / f"{trial_id}.json"


def extends(old: BenchConfig, new: BenchConfig) -> bool:
    """``new`` has every trial of ``old``, each exactly as it was (more trials per category, Table IV
    or Fig. 2 switched on, another suite): the run grows and nothing it finished changes."""
    if old.run_settings() != new.run_settings():
        return False
    grown = {t.id: t.to_dict() for t in build_trials(new)}
    return all(grown.get(t.id) == t.to_dict() for t in build_trials(old))


class ResultsFolder:
    def __init__(self, path, run: dict):
        self.path = Path(path)
        self.run = run
        self._lock_fd: int | None = None

    # --- reading -------------------------------------------------------------------------
    @classmethod
    def open(cls, path, *, allow_partial: bool = False) -> "ResultsFolder":
        """A finished run for reading (tables, what-ifs); an unfinished one is an error unless allowed."""
        path = Path(path).expanduser()
        if path.is_file() and path.name == RUN_FILE:
            path = path.parent
        run_file = path / RUN_FILE
        if not run_file.is_file():
            raise NotFoundError(f"{path} is not a benchmark results folder (no {RUN_FILE})",
                                hint="make one with: ovgrasp-studio bench run --out FOLDER")
        folder = cls(path, read_json(run_file, "benchmark run file"))
        status = folder.status()
        if status != "complete" and not allow_partial:
            done, total = folder.progress()
            how = "is still running" if status == "running" else "was interrupted"
            raise RunIncompleteError(
                f"the run in {path} {how}: {done} of {total} trials finished",
                hint="resume it (finished trials are skipped): "
                     f"{folder.run.get('resume_command') or 'ovgrasp-studio bench run --out ' + str(path)}"
                     "; or pass --partial to read the finished trials as they are")
        return folder

    def status(self) -> str:
        status = self.run.get("status", "running")
        if status == "running" and not self._locked_by_someone():
            return "interrupted"
        return status

    def _locked_by_someone(self) -> bool:
        return self._lock_fd is not None or locks.held(self.path / LOCK_FILE)

    @property
    def config(self) -> BenchConfig:
        return BenchConfig.from_dict(self.run["config"], version=self.run.get("config_version", 1))

    @property
    def store_root(self) -> str:
        return self.run["store"]

    def trials(self) -> list[Trial]:
        return build_trials(self.config)

    def records(self) -> dict[str, dict]:
        """Every recorded trial (ok or error) by id; files of a different schema are an error."""
        out = {}
        folder = self.path / TRIALS_DIR
        if folder.is_dir():
            for f in sorted(folder.glob("*.json")):
                record = read_json(f, "trial record")
                if record.get("trial") != f.stem:
                    raise InvalidInputError(f"{f} holds trial {record.get('trial')!r}, not {f.stem!r}",
                                            hint="trial files are named by their trial id; do not rename them")
                out[f.stem] = record
        return out

    def ok_records(self, kind: str | None = None) -> list[dict]:
        """The config's trials that finished, in trial order (trials outside the config are ignored)."""
        records = self.records()
        return [records[t.id] for t in self.trials() if t.id in records and records[t.id]["status"] == "ok"
                and (kind is None or t.kind == kind)]

    def progress(self) -> tuple[int, int]:
        records = self.records()
        trials = self.trials()
        return sum(1 for t in trials if records.get(t.id, {}).get("status") == "ok"), len(trials)

    # --- writing -------------------------------------------------------------------------
    @classmethod
    def for_run(cls, path, config: BenchConfig, store_root, *, command: str, machine: dict) -> "ResultsFolder":
        """Create the folder, or resume the run in it with the same configuration, or extend it
        with one that keeps every one of its trials as it is (``extends``): a run in parts."""
        path = Path(path).expanduser()
        path.mkdir(parents=True, exist_ok=True)
        run_file = path / RUN_FILE
        folder = cls(path, {})
        folder._lock()
        try:
            if run_file.exists():
                old = read_json(run_file, "benchmark run file")
                old_config = BenchConfig.from_dict(old["config"], version=old.get("config_version", 1))
                if old_config.run_settings() != config.run_settings():
                    old_settings = old_config.run_settings()
                    changed = sorted(k for k, v in config.run_settings().items() if old_settings.get(k) != v)
                    raise InvalidInputError(
                        f"{path} holds a run with other settings ({', '.join(changed)} differ)",
                        hint="resume with the same settings (only the trial counts and categories may change), "
                             "or pick a new --out")
                if old_config.to_dict() != config.to_dict() and not extends(old_config, config):
                    old_d, new_d = old_config.flat(), config.flat()
                    changed = ", ".join(f"{k} {old_d[k]!r} -> {new_d[k]!r}" for k in sorted(new_d)
                                        if old_d.get(k) != new_d[k])
                    raise InvalidInputError(
                        f"{path} holds a {old.get('status', 'running')} run of another configuration ({changed}); "
                        "refusing to rewrite it",
                        hint=f"resume it with its own command ({old.get('resume_command') or 'see its run.json'}), "
                             "extend it with one that only adds trials (every trial it has stays as it is), "
                             "or give a new --out for this configuration")
                if str(Path(store_root).resolve()) != old["store"]:
                    raise InvalidInputError(f"{path}'s sessions are in {old['store']}, not {store_root}",
                                            hint=f"resume with --store {old['store']}")
                run = old | {"config": config.to_dict(), "config_version": BenchConfig.SCHEMA_VERSION,
                             "resumed": old.get("resumed", 0) + 1}
            else:
                run = {"schema": SCHEMA, "config": config.to_dict(), "config_version": BenchConfig.SCHEMA_VERSION,
                       "store": str(Path(store_root).resolve()),
                       "sessions": [], "started": machine["date"]}
            history = run.get("commands", [run["command"]] if "command" in run else [])
            run |= {"status": "running", "command": command, "commands": history + [command], "machine": machine,
                    "resume_command": command}
            folder.run = run
            folder.save_run()
        except BaseException:
            folder.release()
            raise
        return folder

    def _lock(self) -> None:
        fd = locks.acquire(self.path / LOCK_FILE)
        if fd is None:
            raise OvgraspError(f"another `bench run` is writing {self.path}",
                               hint="wait for it to finish, or choose another --out") from None
        self._lock_fd = fd

    def release(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def save_trial(self, record: dict) -> None:
        # root: a planted link (trials/ -> elsewhere, a trial file -> ~/.bashrc) is refused, never written through
        write_json(_trial_file(self.path, record["trial"]), record, root=self.path)

    def save_run(self) -> None:
        write_json(self.path / RUN_FILE, self.run, root=self.path)

    def finish(self) -> dict:
        """Mark the run complete and list its sessions (what `ovgrasp-studio report RUN` reads)."""
        records = self.records()
        trials = self.trials()
        ok = [records[t.id] for t in trials if records.get(t.id, {}).get("status") == "ok"]
        errors = [records[t.id] for t in trials if records.get(t.id, {}).get("status") == "error"]
        entries = [{"session": r["session"], "trial": r["trial"], "kind": r["kind"], "category": r["category"],
                    "failure_type": r.get("failure_type")} for r in ok
                   if r["session"] is not None]    # an antipodal trial without a contact pair has none
        # complete sessions, which the report reads; grid trials' sessions stop at rank (bench/trial.py)
        self.run["sessions"] = [e for e in entries if e["kind"] not in GRID_KINDS]
        self.run["grid_sessions"] = [e for e in entries if e["kind"] in GRID_KINDS]
        self.run["trials"] = {"total": len(trials), "ok": len(ok), "errors": len(errors)}
        self.run["errors"] = [{"trial": r["trial"], "error": r.get("error")} for r in errors][:50]
        self.run["status"] = "complete"
        self.save_run()
        return self.run["trials"]
