"""Fixtures shared by several test modules."""

import ovgrasp_studio  # noqa: F401  (its thread policy must reach libgomp before torch loads it)
import pytest
import torch

from support.studio import copy_session, fail_best_grasp, hold_by_wrong_part
from support.synthetic import PARAMS, build_session

from ovgrasp_studio.objects.library import load_object
from ovgrasp_studio.session import SessionStore


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Torch on one thread in every test: its OpenMP workers spin-wait, and on a loaded 2-core
    machine two threads collapse (docs/generation.md, Speed)."""
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)

@pytest.fixture(scope="module")
def box():
    """Library box/000 (the trial and sampling tests' plain object)."""
    return load_object("box/000")


@pytest.fixture(scope="module")
def mug():
    """Library mug/000 (a handle, a rim and a body)."""
    return load_object("mug/000")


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
    # the copies' outcomes were edited after judging: their index summary is judged from the caches,
    # as every studio surface judges them
    from ovgrasp_studio.pipeline.index_summary import refresh

    refresh(list(ids.values()), root)
    return root, ids
