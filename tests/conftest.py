"""Fixtures shared by the studio tests (notebook panels, browser, mask editor, reports)."""

import pytest

from test_notebook_helpers import copy_session, fail_best_grasp, hold_by_wrong_part
from test_recording_session import PARAMS, build_session

from ovgrasp_studio.session import SessionStore

@pytest.fixture(scope="session")
def studio_store(tmp_path_factory):
    """One small synthetic session (K = 8, 2 views) and copies with failures of each kind.

    Built once per test process; tests that write to a session make their own copy first."""
    root = tmp_path_factory.mktemp("studio-sessions")
    base = build_session(root, params=PARAMS)
    ids = {"success": base,
           "geometric": copy_session(root, base, base + "-geo", fail_best_grasp),
           "semantic": copy_session(root, base, base + "-sem", hold_by_wrong_part)}
    SessionStore(root).rebuild_index()
    return root, ids
