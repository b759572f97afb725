"""The terminal while a command works (ovgrasp_studio/progress.py): every stage line ends with its
time; bars are drawn on a terminal only, so pipes, logs and --json stay clean."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys

import pytest

from ovgrasp_studio import progress
from ovgrasp_studio.pipeline.graph import RunContext, Stage, run_stages
from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.session import SessionStore

TIME = r"\d+ ms|\d+\.\d s|\d+ min \d\d s"


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_durations_read_as_a_person_reads_them():
    assert [progress.duration(ms) for ms in (3.4, 999, 3240, 59_949, 125_000)] == \
        ["3 ms", "999 ms", "3.2 s", "59.9 s", "2 min 05 s"]


def test_bars_are_drawn_on_a_terminal_only():
    log = io.StringIO()
    silent = progress.bar(5, "SAM", stream=log)
    assert isinstance(silent, progress.NullBar)
    with silent:
        silent.update(3)
    assert log.getvalue() == "" and silent.n == 3
    tty = Terminal()
    with progress.bar(5, "SAM", unit="view", stream=tty) as drawn:
        drawn.update(5)
    assert tty.getvalue().startswith("\rSAM:") and "view/s" in tty.getvalue()   # drawn, then cleared
    assert isinstance(progress.bar(5, "SAM", stream=tty, enabled=False), progress.NullBar)   # --json


def test_a_stage_line_ends_with_its_time_in_a_log_and_on_a_terminal():
    log = io.StringIO()
    lines = progress.StageLines("[s1]", stream=log)
    with lines.stage("observe"):
        pass
    with pytest.raises(RuntimeError):
        with lines.stage("segment"):
            raise RuntimeError("boom")
    assert re.fullmatch(rf"\[s1\] observe \.\.\. ({TIME})\n\[s1\] segment \.\.\. failed\n", log.getvalue())
    assert "\r" not in log.getvalue()                                 # a log holds no carriage returns
    tty = Terminal()
    lines = progress.StageLines("[s1]", stream=tty)
    lines.start("segment")
    with lines.bar(2, "SAM", "view") as b:                            # the bar takes the line ...
        b.update(2)
    lines.end("segment", 3240.0)
    out = tty.getvalue()
    assert "[s1] segment SAM" in out                                  # ... led by the stage's name
    assert out.endswith("\r\x1b[K[s1] segment ... 3.2 s\n")           # ... and the finished line replaces it


def _stages(calls):
    def make(name, ticks=0):
        def run(ctx):
            with ctx.bar(ticks, "steps", "step") as bar:
                for _ in range(ticks):
                    bar.update(1)
            calls.append(name)
            ctx.session.save_json(name, "out", {"seed": ctx.params.seed})
        return run
    return [Stage("observe", make("observe"), params=("seed",)),
            Stage("generate", make("generate", ticks=3), deps=("observe",), params=("w_sem",))]


def test_run_stages_writes_a_line_per_stage_it_runs_and_none_for_cached_ones(tmp_path):
    session = SessionStore(tmp_path).create("pipeline", {"object": "box/000"}, {})
    try:
        def run(params, stream):
            ctx = RunContext(session=session, params=params, inputs=session.manifest["inputs"], models=None,
                             source=None)
            return run_stages(ctx, _stages([]), has_ground_truth=True, progress=progress.StageLines("[x]", stream))

        log = io.StringIO()
        run(PipelineParams(), log)
        assert re.fullmatch(rf"\[x\] observe \.\.\. ({TIME})\n\[x\] generate \.\.\. ({TIME})\n", log.getvalue())
        tty = Terminal()
        assert run(PipelineParams(w_sem=0.9), tty) == {"observe": "cached", "generate": "ran"}
        assert "observe" not in tty.getvalue() and "[x] generate steps" in tty.getvalue()   # the stage's own bar
        assert re.search(rf"\r\x1b\[K\[x\] generate \.\.\. ({TIME})\n$", tty.getvalue())
    finally:
        session.close()


def _cli(*args, store):
    env = os.environ | {"OVGRASP_SESSIONS": str(store), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, "-m", "ovgrasp_studio.cli", *args], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc


def test_observe_prints_timed_stage_lines_and_json_stays_clean(tmp_path):
    text = _cli("observe", "--object", "box/001", store=tmp_path)
    stage_lines = [ln for ln in text.stderr.splitlines() if ln.startswith("[")]
    assert [ln.split()[1] for ln in stage_lines] == ["observe", "segment_scene"]
    assert all(re.search(rf" \.\.\. ({TIME})$", ln) for ln in stage_lines), text.stderr
    quiet = _cli("observe", "--object", "box/001", "--json", store=tmp_path)
    assert json.loads(quiet.stdout)["session"] and "..." not in quiet.stderr and "\r" not in quiet.stderr


def test_rerank_prints_timed_stage_lines(studio_store, tmp_path):
    from support.studio import copy_session

    root, ids = studio_store
    sid = copy_session(root, ids["success"], "rerank-copy", dest_root=tmp_path)
    proc = _cli("rerank", sid, "--w-sem", "0.5", "--name", "half", "--store", str(tmp_path), store=tmp_path)
    stage_lines = [ln for ln in proc.stderr.splitlines() if ln.startswith(f"[{sid}]")]
    assert [ln.split()[1] for ln in stage_lines] == ["rank@half", "judge@half"], proc.stderr
    assert all(re.search(rf" \.\.\. ({TIME})$", ln) for ln in stage_lines)
