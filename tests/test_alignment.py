"""SAR's semantic check (Sec. IV-B): contacts within 2 cm of the asked-for part's surface."""

import numpy as np
import pytest

from ovgrasp_studio.objects.library import load_object
from ovgrasp_studio.pipeline.alignment import SAR_DELTA_M, PartAlignment, distance_text, fingers_on_part


@pytest.fixture(scope="module")
def mug():
    return load_object("mug/000")


def ring_point(mug, degrees: float, z: float = 0.042) -> tuple:
    """A point on the mug body's outer wall, `degrees` round from the side facing the handle."""
    lo, hi = mug.part_mesh("body").bounds
    centre, radius = (lo[:2] + hi[:2]) / 2, (hi[1] - lo[1]) / 2
    a = np.radians(degrees)
    return (centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), z)


def held(parts, points=None) -> dict:
    return {"success": True, "reason": "success", "finger_parts": list(parts),
            "finger_points": None if points is None else [list(p) if p is not None else None for p in points]}


def test_contacts_on_near_and_far_from_the_handle(mug):
    bar = mug.meta["anchors"]["handle_grip_bar"]
    half = mug.meta["dims"]["handle_thickness"] / 2
    on_handle = held(["handle", "handle"], [(bar[0] + half, 0.0, bar[2]), (bar[0] - half, 0.0, bar[2])])
    beside = held(["handle", "body"], [(bar[0] + half, 0.0, bar[2]), ring_point(mug, 0, z=0.055)])  # 1.2 cm below the arm
    across = held(["body", "body"], [ring_point(mug, 180), ring_point(mug, 150)])             # the far side

    check = PartAlignment(mug, "handle")
    ok, dist = check.judge([on_handle, beside, across])
    assert dist[0] == pytest.approx([0.0, 0.0], abs=1e-3)
    assert 0.005 < dist[1, 1] < SAR_DELTA_M
    assert (dist[2] > 0.06).all()
    assert ok.tolist() == [True, True, False]
    # the strict rule needs both contacts on the handle's own faces
    assert [fingers_on_part(o, "handle") for o in (on_handle, beside, across)] == [True, False, False]


def test_delta_is_a_parameter(mug):
    beside = held(["handle", "body"], [tuple(mug.meta["anchors"]["handle_grip_bar"]), ring_point(mug, 0, z=0.055)])
    assert PartAlignment(mug, "handle").judge([beside])[0][0]
    assert not PartAlignment(mug, "handle", delta=0.005).judge([beside])[0][0]


def test_legacy_records_and_untargeted_instructions_use_the_labels(mug):
    legacy = held(["handle", "body"])                         # written before contact positions existed
    ok, dist = PartAlignment(mug, "handle").judge([legacy, held(["handle", "handle"])])
    assert ok.tolist() == [False, True] and np.isnan(dist).all()
    # "pick up the mug": any held grasp is aligned, there is no part to measure to
    anywhere = held(["body", "rim"], [ring_point(mug, 180), ring_point(mug, 0, z=0.09)])
    ok, dist = PartAlignment(mug, None).judge([anywhere, held([None, None])])
    assert ok.tolist() == [True, False] and np.isnan(dist).all()
    # a part the object does not have is never matched
    assert not PartAlignment(mug, "spout").judge([anywhere])[0][0]


def test_distance_text_says_how_far_each_finger_is():
    assert distance_text([0.001, 0.0234], "handle") == "0.1 / 2.3 cm from the handle"
    assert distance_text([None, 0.05], "neck") == "– / 5.0 cm from the neck"
    assert distance_text([None, None], "neck") is None and distance_text(None, "neck") is None
