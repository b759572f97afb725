"""Reliability (issue #19): the hostile-input regression cases, then a longer run of the fuzz.

    .venv/bin/python benchmarks/bench_reliability.py [--seconds 240] [--scale 20] [--seed 0]

1. The regression cases: every test of tests/test_*_hostile.py, tests/test_escape*.py, the
   #19 tests of the PLY reader and `view`, and the CI-sized fuzz test (one case per target),
   run by pytest in a child process (junit XML).
2. The fuzz of tests/support/fuzz.py (the same strategies and judge as the test), driven by
   Hypothesis for ``--seconds`` in all (split evenly between the targets), at most
   ``scale`` x the test's examples per target, every outcome counted instead of asserted.

Writes benchmarks/results/reliability.json: cases, passed, inputs_tried, tracebacks, hangs,
files_outside_store (each fuzz failure listed with its target and input), the command.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# this checkout's package, not whichever one the interpreter has installed (a worktree's venv
# may be another checkout's): the cases' pytest child gets the same path
sys.path[:0] = [str(ROOT), str(ROOT / "benchmarks"), str(ROOT / "tests")]

import ovgrasp_studio  # noqa: E402  (the thread policy, before anything imports torch)

if Path(ovgrasp_studio.__file__).resolve().parents[1] != ROOT:
    raise SystemExit(f"measuring {ovgrasp_studio.__file__}, not this checkout's package ({ROOT})")

import argparse  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import xml.etree.ElementTree as ET  # noqa: E402

os.environ.setdefault("HYPOTHESIS_STORAGE_DIRECTORY", os.path.join(tempfile.gettempdir(), "ovgrasp-hypothesis"))
from common import RESULTS, command_line, machine_info  # noqa: E402

from ovgrasp_studio.atomic import write_json  # noqa: E402

CASES = ["tests/test_store_hostile.py", "tests/test_inputs_hostile.py", "tests/test_bench_hostile.py",
         "tests/test_writes_hostile.py", "tests/test_escape.py", "tests/test_escape_outputs.py",
         "tests/test_perception_io.py::test_ascii_rows_with_the_wrong_number_of_values_are_refused",
         "tests/test_recording_viewer.py::test_sigterm_and_sighup_stop_the_viewer_too",
         "tests/test_fuzz_reliability.py"]


def run_cases() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        xml = Path(tmp) / "cases.xml"
        env = dict(os.environ, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE",
                   PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
        started = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={xml}",
                               *CASES], cwd=ROOT, env=env, capture_output=True, text=True)
        seconds = time.perf_counter() - started
        if not xml.exists():
            raise SystemExit(f"pytest wrote no report (exit {proc.returncode}):\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
        cases, failed = [], []
        for case in ET.parse(xml).iter("testcase"):
            name = f"{case.get('classname')}::{case.get('name')}"
            cases.append(name)
            if case.find("failure") is not None or case.find("error") is not None:
                failed.append(name)
            elif case.find("skipped") is not None:
                failed.append(name + " (skipped)")
    return {"cases": len(cases), "passed": len(cases) - len(failed), "failed": failed,
            "cases_seconds": round(seconds, 1)}


def run_fuzz(seconds: float, scale: float, seed: int) -> dict:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import seed as hypothesis_seed
    from support.fuzz import TARGETS, TEST_EXAMPLES, Sandbox, Tally, prepare, run_case

    tally = Tally()
    started = time.perf_counter()
    per_target = seconds / len(TARGETS)
    def fuzzer(target, runner, strategy, deadline):
        @hypothesis_seed(seed)
        @settings(max_examples=int(TEST_EXAMPLES[target] * scale), deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))
        @given(strategy)
        def one(args):
            if time.monotonic() > deadline:
                return
            with tempfile.TemporaryDirectory() as base:
                run_case(Sandbox(Path(base)), target, runner, *args, tally=tally)
        return one

    for target, (runner, strategy) in TARGETS.items():
        prepare(target)                            # outside the target's time (the record target's session)
        fuzzer(target, runner, strategy, time.monotonic() + per_target)()
        counts = tally.by_target[target]
        print(f"{target:<12} {counts['tried']:>6} inputs, {counts['failed']} failed", file=sys.stderr, flush=True)
    return {"inputs_tried": tally.tried, "inputs_passed": tally.passed, "clear_errors": tally.expected_errors,
            "tracebacks": len(tally.tracebacks), "hangs": len(tally.hangs),
            "files_outside_store": len(tally.outside), "by_target": tally.by_target,
            "failures": (tally.tracebacks + tally.hangs + tally.outside)[:50],
            "fuzz_seconds": round(time.perf_counter() - started, 1)}


def _commit() -> str:
    """The commit measured, with "+changes" when the work tree differs from it."""
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                           text=True).stdout.strip()
    return (head or "unknown") + ("+changes" if dirty else "")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=240.0, help="fuzz time in all (default 240)")
    parser.add_argument("--scale", type=float, default=20.0, help="examples per target, x the test's (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="Hypothesis seed (default 0)")
    args = parser.parse_args()
    if args.seconds <= 0 or args.scale <= 0:
        parser.error("--seconds and --scale must be positive")
    result = {"command": command_line(), "machine": machine_info(), "commit": _commit()}
    result |= run_cases()
    result |= run_fuzz(args.seconds, args.scale, args.seed)
    RESULTS.mkdir(exist_ok=True)
    write_json(RESULTS / "reliability.json", result)
    print(f"cases {result['passed']}/{result['cases']} passed; fuzz {result['inputs_tried']} inputs: "
          f"{result['tracebacks']} tracebacks, {result['hangs']} hangs, {result['files_outside_store']} with files "
          f"outside the store -> {RESULTS / 'reliability.json'}")


if __name__ == "__main__":
    main()
