"""Calibration: grasps whose outcome a person can call in advance must come out that way.

Grasps are placed from each object's own dimensions (ObjectModel.meta), so the tests
follow the procedural generator rather than hard-coded coordinates. docs/simulation.md
explains the parameters these outcomes pin down.
"""

from dataclasses import replace

import numpy as np
import pytest

from ovgrasp_studio.gripper import MAX_WIDTH, PAD_Z_MAX, TCP_Z, pose_from_tcp
from ovgrasp_studio.objects.library import load_object
from ovgrasp_studio.simulation import TrialParams, run_trial

FAILURES = {"no_contact", "knocked_over", "slipped_during_lift", "dropped_in_shake"}   # after a trial ran
PAD_REACH = PAD_Z_MAX - TCP_Z          # fingertip beyond the TCP along the approach


@pytest.fixture(scope="module")
def hammer():
    return load_object("hammer/000")


def box_extent(box):
    lo, hi = box.mesh.bounds
    return lo, hi


def narrow_axis(box) -> int:
    """The horizontal axis the hand closes across (the box's narrow side)."""
    lo, hi = box_extent(box)
    return int(np.argmin((hi - lo)[:2]))


def tilted_down(direction, degrees=20.0) -> np.ndarray:
    """A horizontal approach direction turned downwards, so a side grasp's palm clears the table."""
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    t = np.radians(degrees)
    return d * np.cos(t) + np.array([0.0, 0.0, -np.sin(t)])


def test_box_fixture_is_graspable_across_its_narrow_side(box):
    lo, hi = box_extent(box)
    assert (hi - lo)[narrow_axis(box)] < MAX_WIDTH - 0.01


def test_top_down_grasp_on_the_box_faces_succeeds(box):
    lo, hi = box_extent(box)
    closing = np.eye(3)[narrow_axis(box)]
    for offset in (0.0, 0.3):    # centred, and 30 % of the way to the end
        long_axis = 1 - narrow_axis(box)
        tcp = np.zeros(3)
        tcp[long_axis] = offset * hi[long_axis]
        tcp[2] = hi[2] - 0.015
        outcome = run_trial(box, pose_from_tcp(tcp, [0, 0, -1], closing))
        assert outcome.success, outcome.detail
        assert outcome.reason == "success"
        assert outcome.drift_m < 0.01
        assert outcome.finger_parts == ("lid", "lid")
        # each finger's contact, in the object frame: near the lid's height, on opposite faces
        left, right = np.asarray(outcome.finger_points)
        assert hi[2] - 0.03 < left[2] <= hi[2] + 1e-3 and hi[2] - 0.03 < right[2] <= hi[2] + 1e-3
        axis = narrow_axis(box)
        assert abs(left[axis] - right[axis]) == pytest.approx(hi[axis] - lo[axis], abs=3e-3)


def test_side_grasp_on_the_box_body_succeeds(box):
    lo, hi = box_extent(box)
    long_axis = 1 - narrow_axis(box)
    # from the box's end, along its length, tilted 20 deg down: level, the 6.3 cm palm would
    # reach into the table (protocol 2 has one) at this height
    approach = tilted_down(np.eye(3)[long_axis])
    tcp = np.zeros(3)
    tcp[long_axis] = lo[long_axis] + 0.012
    tcp[2] = 0.4 * hi[2]                             # on the body, below the lid
    outcome = run_trial(box, pose_from_tcp(tcp, approach, np.eye(3)[narrow_axis(box)]))
    assert outcome.success, outcome.detail
    assert outcome.finger_parts == ("body", "body")


def test_grasp_in_empty_air_has_no_contact(box):
    outcome = run_trial(box, pose_from_tcp([0.5, 0.5, 0.5], [0, 0, -1], [0, 1, 0]))
    assert outcome.reason == "no_contact" and not outcome.success
    assert outcome.finger_parts == (None, None) and outcome.finger_points == (None, None)
    assert "neither finger" in outcome.detail


def test_grasp_deep_in_the_box_collides_at_start(box):
    lo, hi = box_extent(box)
    # TCP at the box's bottom: the palm sits inside the box
    outcome = run_trial(box, pose_from_tcp([0, 0, 0.005], [0, 0, -1], np.eye(3)[narrow_axis(box)]))
    assert outcome.reason == "collision_at_start"
    assert "penetrates" in outcome.detail and "palm" in outcome.detail


def test_grasp_across_a_box_corner_fails(box):
    lo, hi = box_extent(box)
    corner = np.array([hi[0], hi[1], hi[2]])
    # pads meet the two side faces at 45 degrees: with friction below 1 the box squirts out
    tcp = corner - 0.003
    outcome = run_trial(box, pose_from_tcp(tcp, [-1, -1, -1], [1, -1, 0]))
    assert outcome.reason in FAILURES, outcome.detail


def test_grasp_across_a_vertical_box_edge_fails(box):
    lo, hi = box_extent(box)
    tcp = np.array([hi[0] - 0.003, hi[1] - 0.003, 0.4 * hi[2]])   # on the body's vertical edge
    outcome = run_trial(box, pose_from_tcp(tcp, tilted_down([-1, -1, 0]), [1, -1, 0]))   # palm clear of the table
    assert outcome.reason in FAILURES, outcome.detail


def test_pads_catching_only_the_edge_of_the_box_end_fail(box):
    lo, hi = box_extent(box)
    long_axis = 1 - narrow_axis(box)
    tcp = np.zeros(3)
    # 1 mm of pad overlaps the box, at the lowest height where a level hand's palm clears the
    # table (protocol 2); 2-3 mm hold there under both protocols (the old 3 mm at 40 % of the
    # height needed the palm inside the table)
    tcp[long_axis] = lo[long_axis] - PAD_REACH + 0.001
    tcp[2] = 0.62 * hi[2]
    outcome = run_trial(box, pose_from_tcp(tcp, np.eye(3)[long_axis], np.eye(3)[narrow_axis(box)]))
    assert outcome.reason in FAILURES, outcome.detail


def test_the_70_newton_grip_follows_coulomb_friction(box):
    # 2 pads x 70 N x mu must carry m g: 2 kg needs mu > 0.14
    grasp = pose_from_tcp([0, 0, box.mesh.bounds[1][2] - 0.015], [0, 0, -1], np.eye(3)[narrow_axis(box)])
    slippery = run_trial(replace(box, mass=2.0, friction=0.1), grasp)
    assert slippery.reason == "slipped_during_lift", slippery.detail
    grippy = run_trial(replace(box, mass=2.0, friction=0.3), grasp)
    assert grippy.success, grippy.detail


@pytest.mark.slow   # the mug's convex decomposition takes ~10 s the first time (then cached)
def test_grasp_across_the_mug_handle_succeeds_and_touches_the_handle(mug):
    bar = np.array(mug.meta["anchors"]["handle_grip_bar"])
    for approach in ([-1, 0, 0], [0, 0, -1]):        # from outside the handle, and from above
        outcome = run_trial(mug, pose_from_tcp(bar, approach, [0, 1, 0]))
        assert outcome.success, outcome.detail
        assert outcome.finger_parts == ("handle", "handle")


def hammer_handle_grasp(hammer, x):
    z = hammer.meta["dims"]["head_height"] / 2
    return pose_from_tcp([x, 0.0, z], [0, 0, -1], [0, 1, 0])


def test_grasp_around_the_hammer_handle_succeeds(hammer):
    com_x = float(hammer.mesh.center_mass[0])
    for lever in (0.03, 0.09):     # handle grasps 3 and 9 cm from the centre of mass
        outcome = run_trial(hammer, hammer_handle_grasp(hammer, com_x - lever))
        assert outcome.success, outcome.detail
        assert outcome.finger_parts == ("handle", "handle")


def test_hammer_held_at_the_far_end_of_its_handle_turns_out_of_the_hand(hammer):
    # The calibration's point: 19 cm from the centre of mass the shake twists the hammer out
    # with the default torsional friction (0.005), whatever the shake's phases, while an
    # over-sticky 0.03 would hold it.
    lo, _ = hammer.mesh.bounds
    far_end = hammer_handle_grasp(hammer, lo[0] + 0.02)
    for seed in range(3):
        outcome = run_trial(hammer, far_end, seed=seed)
        assert outcome.reason == "dropped_in_shake", outcome.detail
        assert outcome.drift_m >= TrialParams().max_drift
    sticky = run_trial(hammer, far_end, params=replace(TrialParams(), torsional_friction=0.03))
    assert sticky.success, sticky.detail
