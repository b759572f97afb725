"""The real semantic branch end to end through the stage graph (no stand-ins)."""

import json

import numpy as np
import pytest

from ovgrasp_studio.pipeline.params import PipelineParams
from ovgrasp_studio.pipeline.run import resume, run_pipeline
from ovgrasp_studio.pipeline.source import Source
from ovgrasp_studio.recording import record_result
from ovgrasp_studio.session import SessionStore


@pytest.fixture(scope="module")
def partial(tmp_path_factory):
    store = tmp_path_factory.mktemp("sessions")
    result = run_pipeline(Source.library("mug/003"), "grasp the mug by its handle", PipelineParams(),
                          store_root=store, progress=False, stop_after="fuse")
    return store, record_result(result, store_root=store, progress=False)     # as the CLI does after a run


@pytest.mark.slow
def test_the_mug_handle_is_grounded_on_the_ground_truth_handle(partial):
    store, result = partial
    assert result["status"] == "partial" and result["target"]["part"] == "handle"
    assert result["fusion"]["status"] == "ok"
    grounding = result["grounding"]
    assert grounding["iou"] > 0.5 and grounding["precision"] > 0.7
    session = SessionStore(store).open(result["session"])
    assert session.status == "partial"
    scores = session.load_array("fuse", "point_scores")
    assert scores.shape == (4096,) and np.isfinite(scores).sum() > 100
    assert json.loads((session.path / "session.json").read_text())["stages"]["segment"]["status"] == "complete"
    assert (session.path / "recording.rrd").stat().st_size > 10_000


@pytest.mark.slow
def test_an_unreadable_instruction_creates_no_session(tmp_path):
    from ovgrasp_studio.errors import InvalidInputError

    with pytest.raises(InvalidInputError):
        run_pipeline(Source.library("mug/003"), "dance with me", PipelineParams(), store_root=tmp_path, progress=False)
    assert not [p for p in tmp_path.iterdir() if p.is_dir()]


@pytest.mark.slow
def test_resume_of_a_finished_prefix_reruns_nothing(partial):
    store, result = partial
    again = resume(result["session"], store_root=store, progress=False, stop_after="fuse")
    manifest = SessionStore(store).open(result["session"]).manifest
    assert set(manifest["last_run"]["stages"].values()) == {"cached"}
    assert again["grounding"] == result["grounding"]
