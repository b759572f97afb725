"""The studio tests' copies of the synthetic session carry the failures they were given (support/studio.py)."""


def test_copies_carry_the_failures_they_were_given(studio_store):
    from ovgrasp_studio.pipeline.live import LiveSession

    root, ids = studio_store
    kinds = {k: LiveSession.load(sid, root).verdict(LiveSession.load(sid, root).rank())["failure_type"]
             for k, sid in ids.items()}
    assert kinds == {"success": "success", "geometric": "geometric_miss", "semantic": "semantic_miss"}
