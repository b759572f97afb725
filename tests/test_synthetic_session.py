"""The synthetic session every studio and recording test builds on (support/synthetic.py)."""

import pytest

from support.synthetic import K, T, build_session

from ovgrasp_studio.pipeline.stages import STAGES
from ovgrasp_studio.session import SessionStore


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return tmp_path_factory.mktemp("sessions")


def test_the_synthetic_session_is_complete_and_has_the_documented_files(store):
    sid = build_session(store)
    with SessionStore(store).open(sid) as s:
        assert s.status == "complete"
        assert all(s.stage_status(name) == "complete" for name in [st.name for st in STAGES])
        assert s.load_npz("generate", "trajectory")["trajectory"].shape == (T + 1, K, 4, 4)
        assert len(s.load_npz("segment", "masks_0")["masks"]) >= 3
        assert s.load_json("rank", "best")["best"] is not None
        assert any(s.stage_dir("rollouts").glob("rollout_*.npz"))
        assert "strict" in s.manifest["variants"]
