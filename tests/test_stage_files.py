"""The stage-file layer (pipeline/files): one layout per record, older layouts read in one
place, writes that leave the files as they were, and no reader of stage files elsewhere."""

from __future__ import annotations

import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from ovgrasp_studio.pipeline.files import BestMask, BestMasks, MaskScores, StageFiles
from ovgrasp_studio.session import SessionStore

PACKAGE = Path(__file__).resolve().parents[1] / "ovgrasp_studio"


@pytest.fixture
def session(tmp_path):
    s = SessionStore(tmp_path).create("pipeline", {"object": "mug/003"}, {"n_views": 2})
    yield s
    s.close()


def fusion_result():
    """What best_masks.json is made from (the fields of grounding.fusion.FusionResult it reads)."""
    return SimpleNamespace(chosen=np.array([3, -1, -2]), view_scores=np.array([0.31, np.nan, 0.9], np.float32),
                           view_status=("ok", "no_masks", "ok"), corrected=np.array([False, False, True]),
                           tau_s=0.25, lift="visible", status="ok", reason=None,
                           corrections=[{"view": 2, "kind": "mask", "score": 1.0}])


def test_best_masks_are_written_in_the_documented_layout_and_read_back(session):
    files = StageFiles(session)
    files.write_best_masks(BestMasks.from_fusion(fusion_result()))
    record = json.loads(session.file("fuse", "best_masks.json").read_text())
    assert record == {"views": [{"view": 0, "mask": 3, "score": pytest.approx(0.31), "status": "ok", "corrected": False},
                                {"view": 1, "mask": None, "score": None, "status": "no_masks", "corrected": False},
                                {"view": 2, "mask": None, "score": pytest.approx(0.9), "status": "ok",
                                 "corrected": True}],
                      "tau_s": 0.25, "lift": "visible", "status": "ok", "reason": None,
                      "corrections": [{"view": 2, "kind": "mask", "score": 1.0}]}
    read = StageFiles(session).best_masks()
    assert read == files.best_masks() and read.to_record() == record
    assert read.chosen(3) == [3, None, None] and read.entry(2).corrected


@pytest.mark.parametrize("record, chosen, score0", [
    ({"views": [{"view": 1, "mask": 4}, {"view": 0, "index": 2, "score": 0.2}]}, [2, 4, None], 0.2),
    ([{"best_mask": 5, "score": "n/a"}, {"mask": -2}], [5, None, None], None),
    ({"chosen": [1, -1, 0], "tau_s": 0.3}, [1, None, 0], None),
])
def test_older_best_masks_layouts_are_read(session, record, chosen, score0):
    session.save_json("fuse", "best_masks", record)
    best = StageFiles(session).best_masks()
    assert best.chosen(3) == chosen
    assert best.entry(0).score == score0


def test_a_best_masks_record_in_no_layout_reads_as_none(session):
    files = StageFiles(session)
    assert files.best_masks() is None                  # absent
    session.save_json("fuse", "best_masks", {"something": "else"})
    assert StageFiles(session).best_masks() is None


def test_mask_scores_per_view_and_the_recordings_padded_row(session):
    files = StageFiles(session)
    files.write_mask_scores([[0.1, 0.3], [], [0.2]])
    table = session.load_table("score", "scores")
    assert table["view"].dtype == np.int32 and table["score"].dtype == np.float32
    read = StageFiles(session).mask_scores()
    assert [list(s) for s in read.by_view(3)] == [[pytest.approx(0.1), pytest.approx(0.3)], [], [pytest.approx(0.2)]]
    assert np.isnan(read.of_view(0, 3)[2]) and read.of_view(0, 3)[1] == pytest.approx(0.3)
    assert isinstance(read, MaskScores) and len(read) == 3


def test_masks_older_than_prompts_and_segments_are_read(session):
    masks = np.zeros((2, 4, 4), bool)
    session.save_npz("segment", "masks_0", masks=masks, predicted_iou=np.ones(2, np.float32),
                     stability=np.ones(2, np.float32))
    read = StageFiles(session).masks(0)
    assert read.prompts.shape == (0, 2) and list(read.segment) == [-1, -1] and len(read) == 2


def test_corrections_latest_wins_and_a_revert_gives_m_v_back(session):
    files = StageFiles(session)
    first = np.zeros((4, 4), bool)
    first[0, 0] = True
    second = np.ones((4, 4), bool)
    files.write_correction(0, first, {}, "one")
    files.write_correction(1, first, {}, "two")
    files.write_correction(0, second, {}, "three")
    assert set(files.corrections()) == {0, 1} and files.corrections()[0].mask.all()
    files.write_correction(1, None, {"revert_of": "0002-mask_correction.json"}, "undo")
    again = StageFiles(session)
    assert list(again.correction_masks()) == [0] and again.corrections()[0].annotation["reason"] == "three"
    assert [n["file"] for n in again.correction_notes(1)] == ["0002-mask_correction.json",
                                                              "0004-mask_correction.json"]


def test_outcomes_are_none_until_simulate_completes(session):
    files = StageFiles(session)
    assert files.outcomes() is None
    with session.stage("simulate"):
        session.save_json("simulate", "outcomes", [{"success": True}])
    assert StageFiles(session).outcomes() == [{"success": True}]


def test_best_mask_chosen_never_indexes_with_a_negative():
    assert BestMask(view=0, mask=-2, score=None, status=None).chosen is None


# Stage files are read and written in pipeline/files only; what else touches a session's
# stage folder goes through StageFiles (sam_embeddings is a cache with no stage record).
DIRECT = re.compile(r"\.(load|save)_(json|array|npz|table|png)\(")
ALLOWED = {"pipeline/sam_embeddings.py"}


def test_no_stage_file_is_read_or_written_outside_the_layer():
    offenders = []
    for folder in ("pipeline", "recording", "report", "notebook", "bench", "cli"):
        for path in sorted((PACKAGE / folder).rglob("*.py")):
            rel = path.relative_to(PACKAGE).as_posix()
            if rel.startswith("pipeline/files/") or rel in ALLOWED:
                continue
            offenders += [f"{rel}:{i}" for i, line in enumerate(path.read_text().splitlines(), 1)
                          if DIRECT.search(line)]
    assert offenders == []
