"""A bounded fuzz (issue #19): malformed manifests, stage files, PLY/NPZ/OBJ/STL bytes,
instructions and flag values thrown at the store, the readers and the CLI; `view` argument
parsing, `record` on damaged session folders and `run` flag and source combinations up to the
end of input validation. Each input must end in an OvgraspError (or exit status 2) at worst:
no traceback, no hang, nothing written or changed outside the store (tests/support/fuzz.py
says how each is judged).

Deterministic (derandomize) and bounded: at most FUZZ_SECONDS in all (default 40 s,
$OVGRASP_FUZZ_SECONDS), shared between the targets, and EXAMPLES each (times
$OVGRASP_FUZZ_SCALE), plus the record target's session, built once (~10 s); marked slow.
No example database is written (nothing lands in the work tree).
"""

import os
import tempfile
import time
from pathlib import Path

# Hypothesis keeps caches in ./.hypothesis unless told otherwise: not in the work tree
os.environ.setdefault("HYPOTHESIS_STORAGE_DIRECTORY", os.path.join(tempfile.gettempdir(), "ovgrasp-hypothesis"))

import pytest  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from support.fuzz import TARGETS, TEST_EXAMPLES, Sandbox, prepare, run_case  # noqa: E402

FUZZ_SECONDS = float(os.environ.get("OVGRASP_FUZZ_SECONDS", "40"))
PER_TARGET_S = FUZZ_SECONDS / len(TARGETS)
SCALE = float(os.environ.get("OVGRASP_FUZZ_SCALE", "1"))          # more examples for a longer hunt
MAX_EXAMPLES = {k: max(1, int(n * SCALE)) for k, n in TEST_EXAMPLES.items()}


@pytest.mark.slow
@pytest.mark.parametrize("target", list(TARGETS))
def test_fuzz_finds_no_traceback_hang_or_file_outside_the_store(target):
    runner, strategy = TARGETS[target]
    prepare(target)                                   # e.g. the record target's session, built once (~10 s)
    deadline = time.monotonic() + PER_TARGET_S
    tried, failed = [], []

    @settings(max_examples=MAX_EXAMPLES[target], deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(strategy)
    def one(args):
        if time.monotonic() > deadline and not failed:   # the time bound: the rest pass at once
            return                                       # (not while Hypothesis shrinks a failure)
        tried.append(1)
        with tempfile.TemporaryDirectory() as base:
            problem = run_case(Sandbox(Path(base)), target, runner, *args)
        failed.extend([problem] if problem else [])
        assert problem is None, problem

    one()
    assert tried, "no input was tried"
