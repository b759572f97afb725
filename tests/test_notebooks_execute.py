"""The five walkthrough notebooks run top to bottom (nbclient, widget state not stored) and
print what they promise.

They run against a store of small synthetic sessions (support/studio.py) named through
$OVGRASP_STUDIO_SESSIONS, so they finish in seconds each; without it they would run the real
pipeline on the default object. Notebook 04's apply runs the pipeline's own resume: the real
re-fuse with the correction, re-rank and re-judge (no stand-in: a broken path fails here).
"""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from support.studio import copy_session

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
TESTS = Path(__file__).resolve().parent


def outputs_text(book) -> str:
    parts = []
    for cell in book.cells:
        for out in cell.get("outputs", []):
            parts.append(out.get("text", ""))
            data = out.get("data", {})
            parts.append(data.get("text/plain", "") + data.get("text/html", ""))
            if out.get("output_type") == "error":
                parts.append("ERROR " + out.get("ename", "") + ": " + out.get("evalue", ""))
    return "\n".join(parts)


def run_notebook(name: str, env: dict) -> tuple[nbformat.NotebookNode, str]:
    book = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        NotebookClient(book, timeout=240, kernel_name="python3", store_widget_state=False,
                       resources={"metadata": {"path": str(NOTEBOOKS)}}).execute()
    finally:
        for k, v in old.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
    return book, outputs_text(book)


@pytest.fixture(scope="module")
def notebook_env(studio_store, tmp_path_factory):
    shared, ids = studio_store
    root = tmp_path_factory.mktemp("notebook-store")
    order = [ids["geometric"], ids["success"], ids["semantic"]]
    for sid in order:
        copy_session(shared, sid, sid, dest_root=root)
    env = {"OVGRASP_SESSIONS": str(root), "OVGRASP_STUDIO_SESSIONS": ",".join(order),
           "RERUN_NOTEBOOK_ASSET": "serve-local", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
           "PYTHONPATH": os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH")]))}
    return root, order, env


def assert_clean(text: str) -> None:
    assert "ERROR" not in text and "Traceback" not in text, text[-3000:]


@pytest.mark.slow
def test_01_quickstart(notebook_env):
    root, ids, env = notebook_env
    book, text = run_notebook("01_quickstart", env)
    assert_clean(text)
    assert f"session      {ids[0]}" in text and "target       mug / handle" in text
    assert text.count("w_sem = ") == 3 and "updated in" in text
    assert "geometric_miss" in text        # the first session's stored g* slips


@pytest.mark.slow
def test_02_step_through_denoising(notebook_env):
    _, _, env = notebook_env
    book, text = run_notebook("02_step_through_denoising", env)
    assert_clean(text)
    assert "T = 5 steps, K = 8 candidates (7 kept" in text
    assert any("image/png" in str(c.get("outputs")) for c in book.cells)   # the convergence plot
    assert text.strip().splitlines()[-1].startswith("0.00 cm")  # the last step is the final grasps


@pytest.mark.slow
def test_03_tune_and_inspect_failures(notebook_env):
    _, _, env = notebook_env
    book, text = run_notebook("03_tune_and_inspect_failures", env)
    assert_clean(text)
    assert "3 sessions: GSR 66.7%, SAR 50.0%, H-Mean 57.1%" in text
    assert "r_grip = 0.03: GSR" in text and "w_sem 1.00:" in text
    assert "'geometric_miss': 1" in text and "'semantic_miss': 1" in text and "showing geometric_miss: " in text


@pytest.mark.slow
def test_04_correct_grounding_masks(notebook_env):
    root, ids, env = notebook_env
    book, text = run_notebook("04_correct_grounding_masks", env)
    assert_clean(text)
    assert "the brush stroke lies entirely off" in text and "after undo:" in text
    assert "recorded 0001-mask_correction.json" in text and "reverted with 0002-mask_correction.json" in text
    assert "COCO: 1 image(s), 1 RLE mask(s), categories ['handle']" in text
    assert len(list((root / ids[0] / "annotations").glob("*.json"))) == 2


@pytest.mark.slow
def test_05_failure_report(notebook_env):
    root, ids, env = notebook_env
    book, text = run_notebook("05_failure_report", env)
    assert_clean(text)
    assert "wrote " in text and ".pdf in" in text and "failure type" in text
    reports = list((root / "reports").glob("report-*.html"))
    assert reports and reports[0].with_suffix(".pdf").exists()
