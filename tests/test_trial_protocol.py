"""Trial protocol 2 (issue 16): the table, the approach, rotation in the hand, knocking over,
execution noise, and the protocol version every outcome carries."""

import json
from dataclasses import replace

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.gripper import TCP_Z, lowest_z, pose_from_tcp
from ovgrasp_studio.objects.library import load_object
from ovgrasp_studio.simulation import TrialOutcome, TrialParams, run_trial
from ovgrasp_studio.simulation.outcome import check_protocol
from ovgrasp_studio.simulation.params import TRIAL_PROTOCOL


def narrow(box) -> np.ndarray:
    lo, hi = box.mesh.bounds
    return np.eye(3)[int(np.argmin((hi - lo)[:2]))]


def lid_grasp(box) -> np.ndarray:
    return pose_from_tcp([0, 0, box.mesh.bounds[1][2] - 0.015], [0, 0, -1], narrow(box))


def test_protocol_2_is_the_default_and_every_outcome_says_so(box):
    assert TRIAL_PROTOCOL == 2 and TrialParams().protocol == 2 and TrialParams().hold_time >= 0.5
    v2 = run_trial(box, lid_grasp(box))
    v1 = run_trial(box, lid_grasp(box), params=TrialParams.v1())
    assert v2.success and v1.success
    assert (v2.protocol, v1.protocol) == (2, 1)
    assert json.loads(json.dumps(v2.to_dict()))["protocol"] == 2
    assert TrialOutcome.from_dict(v1.to_dict()) == v1
    # records written before protocol 2 carry no version: they read as protocol 1
    legacy = {k: v for k, v in v2.to_dict().items() if k not in ("protocol", "rotation_deg")}
    assert TrialOutcome.from_dict(legacy).protocol == 1
    with pytest.raises(InvalidInputError):
        TrialOutcome(success=False, reason="approach_collision", drift_m=0.0, finger_parts=(None, None), protocol=1)


def test_trial_params_written_by_protocol_1_read_as_protocol_1():
    old = {k: v for k, v in TrialParams.v1().to_dict().items()
           if k not in ("protocol", "approach_distance", "approach_step", "max_rotation_deg", "noise_m", "noise_deg")}
    back = TrialParams.from_dict(old)
    assert back.protocol == 1 and back.hold_time == pytest.approx(0.1)
    assert TrialParams.from_dict(TrialParams().to_dict()) == TrialParams()
    assert TrialParams.from_dict({}) == TrialParams()
    with pytest.raises(InvalidInputError):
        TrialParams(protocol=3)
    with pytest.raises(InvalidInputError, match="protocol 2"):
        TrialParams.v1(noise_m=0.005)


def test_the_object_rests_on_the_table_under_gravity_from_the_start(box):
    # a hand far away: the box neither falls nor floats (v1 left it hanging in the air)
    away = pose_from_tcp([0.5, 0.5, 0.5], [0, 0, -1], [0, 1, 0])
    for place_z in (0.0, 0.3):        # the table goes under the object wherever it is
        place = np.eye(4)
        place[2, 3] = place_z
        outcome = run_trial(box, place @ away, object_pose=place, record=True)
        assert outcome.reason == "no_contact"
        z = outcome.rollout.object_poses[:, 2, 3]
        assert np.abs(z - place_z).max() < 5e-4


def test_the_hand_touching_the_table_on_its_way_in_is_an_approach_collision(box):
    # a grasp beside the box, the hand coming up at 45 degrees from below the table plane: clear
    # where it ends, but its way in goes through the table
    lo, hi = box.mesh.bounds
    approach = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    grasp = pose_from_tcp([lo[0] - 0.02, 0.0, hi[2] + 0.08], approach, [0, 1, 0])
    assert lowest_z(grasp[None])[0] > 0.0                          # the pose itself is above the table
    outcome = run_trial(box, grasp, record=True)
    assert outcome.reason == "approach_collision", outcome.detail
    assert "the table" in outcome.detail and "before the grasp" in outcome.detail
    assert outcome.finger_parts == (None, None) and not outcome.success
    # the rollout ends where the hand touched, before the grasp
    assert outcome.rollout.hand_poses[-1, 2, 3] < grasp[2, 3] - 0.01
    # protocol 1 teleported the hand: the same grasp closes on air
    assert run_trial(box, grasp, params=TrialParams.v1()).reason == "no_contact"


def test_the_hand_touching_the_object_on_its_way_in_is_an_approach_collision(box):
    # fingers pointing up just above the lid: clear where it ends, but the hand came up
    # through the box (5 cm of approach keeps the table out of the way)
    hi = box.mesh.bounds[1]
    grasp = pose_from_tcp([0.0, 0.0, hi[2] + TCP_Z + 0.028], [0, 0, 1], narrow(box))   # palm 2 mm above the lid
    params = TrialParams(approach_distance=0.05)
    outcome = run_trial(box, grasp, params=params)
    assert outcome.reason == "approach_collision", outcome.detail
    assert "object_part" in outcome.detail
    assert run_trial(box, grasp, params=replace(params, approach_distance=0.0)).reason == "no_contact"


def test_closing_off_centre_on_the_mug_handle_spins_the_mug_but_does_not_knock_it_over(mug):
    # the first pad meets the handle 2.5 cm early and spins the mug ~17 deg on the table
    # before the other pad arrives (protocol 1 floated it round for free): a spin is not a tip,
    # and the grasp that results still holds
    bar = np.array(mug.meta["anchors"]["handle_grip_bar"])
    outcome = run_trial(mug, pose_from_tcp(bar + [0.0, 0.025, 0.0], [0, 0, -1], [0, 1, 0]), record=True)
    assert outcome.success, outcome.detail
    roll = outcome.rollout
    closed = int(np.argmin(np.abs(roll.times - (TrialParams().approach_distance / 0.4 + TrialParams().close_time))))
    spin = roll.object_poses[closed, :3, :3].astype(float) @ roll.object_poses[0, :3, :3].astype(float).T
    assert np.degrees(np.arccos((np.trace(spin) - 1) / 2)) > 10          # it did turn on the table
    assert np.degrees(np.arccos(np.clip(spin[2, 2], -1, 1))) < 5          # about the vertical


@pytest.mark.slow   # the pan's convex decomposition the first time (then cached)
def test_closing_fingers_that_tip_the_pan_knock_it_over():
    # a verified positive of the grasp dataset (protocol 1: it held); on the table the first
    # pad to arrive tips the pan about 18 deg before the grasp closes
    from pathlib import Path

    from ovgrasp_studio.datagen.dataset import read_instance

    data = read_instance(Path(__file__).resolve().parents[1] / "data" / "grasps", "train", "pan/000")
    row = int(np.flatnonzero(data.trial_seed == 848702479)[0])
    pan, pose, seed = load_object("pan/000"), data.poses[row].astype(np.float64), 848702479
    assert data.label[row] == 1
    assert run_trial(pan, pose, seed=seed, params=TrialParams.v1()).success
    outcome = run_trial(pan, pose, seed=seed)
    assert outcome.reason == "knocked_over", outcome.detail
    assert "tipped the object" in outcome.detail and outcome.rotation_deg > TrialParams().max_rotation_deg


def test_an_object_that_turns_in_the_hand_fails_even_when_its_centre_stays(mug):
    # a pinch on the mug handle from outside with little torsional friction: the mug turns
    # ~8 deg about the pads while its centre of mass moves ~1 cm (< the 2 cm drift limit)
    bar = np.array(mug.meta["anchors"]["handle_grip_bar"])
    grasp = pose_from_tcp(bar, [-1, 0, 0], [0, 1, 0])
    loose = TrialParams(torsional_friction=0.0005)
    held = run_trial(mug, grasp, params=loose)
    assert held.success and 5 < held.rotation_deg < 10 and held.drift_m < 0.02, held.detail
    strict = run_trial(mug, grasp, params=replace(loose, max_rotation_deg=5.0))
    assert strict.reason in ("slipped_during_lift", "dropped_in_shake"), strict.detail
    assert "turned" in strict.detail and strict.drift_m < TrialParams().max_drift
    # protocol 1 judged the centre of mass only
    assert run_trial(mug, grasp, params=TrialParams.v1(torsional_friction=0.0005, max_rotation_deg=5.0)).success


def test_execution_noise_is_off_by_default_seeded_and_bounded(box):
    grasp = lid_grasp(box)
    assert run_trial(box, grasp, seed=3).to_dict() == run_trial(box, grasp, seed=3,
                                                                   params=TrialParams(noise_m=0.0)).to_dict()
    noisy = TrialParams(noise_m=0.005, noise_deg=5.0)
    from ovgrasp_studio.simulation.trial import executed_grasp
    moves = []
    for seed in range(20):
        g = executed_grasp(grasp, noisy, seed)
        local = np.linalg.inv(grasp) @ g
        assert np.abs(local[:3, 3]).max() <= 0.005 + 1e-12
        angle = np.degrees(np.arccos(np.clip((np.trace(local[:3, :3]) - 1) / 2, -1, 1)))
        assert angle <= 5.0 + 1e-9
        moves.append(local[:3, 3])
    assert np.std(moves, axis=0).min() > 0.001                  # it does move the grasp
    a, b = run_trial(box, grasp, seed=4, params=noisy), run_trial(box, grasp, seed=4, params=noisy)
    assert a.to_dict() == b.to_dict() and "executed with noise" in a.detail


def test_outcomes_of_another_protocol_are_refused_when_mixed(box):
    v2 = run_trial(box, lid_grasp(box)).to_dict()
    v1 = run_trial(box, lid_grasp(box), params=TrialParams.v1()).to_dict()
    assert check_protocol([v2, v2], "a session") == 2
    assert check_protocol([], "a session") is None
    assert check_protocol([v1], "an old run", expected=1) == 1      # reading an old run as a whole
    legacy = {k: v for k, v in v1.items() if k != "protocol"}
    for mixed in ([v2, v1], [legacy], [v2, legacy]):
        with pytest.raises(InvalidInputError, match="protocol") as err:
            check_protocol(mixed, "a session")
        assert err.value.hint


def test_a_bench_folder_of_another_protocol_is_not_resumed(tmp_path):
    from ovgrasp_studio.bench.run import refuse_other_protocol, run_protocol
    from ovgrasp_studio.bench.schema import SCHEMA

    refuse_other_protocol(tmp_path / "new")                       # nothing there yet
    (tmp_path / "run.json").write_text(json.dumps({"schema": SCHEMA, "status": "complete"}))
    assert run_protocol(json.loads((tmp_path / "run.json").read_text())) == 1   # before protocol 2
    with pytest.raises(InvalidInputError, match="trial protocol 1") as err:
        refuse_other_protocol(tmp_path)
    assert "bench tables" in err.value.hint and "--out" in err.value.hint
    (tmp_path / "run.json").write_text(json.dumps({"schema": SCHEMA, "trial_protocol": TRIAL_PROTOCOL}))
    refuse_other_protocol(tmp_path)


def test_a_session_simulated_by_protocol_1_is_read_but_not_resumed(tmp_path):
    from support.synthetic import build_session

    from ovgrasp_studio.pipeline.models import ModelRegistry
    from ovgrasp_studio.pipeline.run import resume
    from ovgrasp_studio.session import SessionStore

    sid = build_session(tmp_path, variant=False)
    session = SessionStore(tmp_path).open(sid, write=True)
    try:
        outcomes = session.load_json("simulate", "outcomes")
        assert {o["protocol"] for o in outcomes} == {TRIAL_PROTOCOL}
        # what a session written before protocol 2 holds: no version in its outcomes
        session.save_json("simulate", "outcomes", [{k: v for k, v in o.items() if k != "protocol"} for o in outcomes])
    finally:
        session.close()
    with pytest.raises(InvalidInputError, match="trial protocol 1") as err:
        resume(sid, store_root=tmp_path, progress=False, models=ModelRegistry())
    assert "new session" in err.value.hint
    from ovgrasp_studio.pipeline.files import StageFiles

    reader = SessionStore(tmp_path).open(sid)
    try:
        assert len(StageFiles(reader).outcomes()) == len(outcomes)   # still read as it is
    finally:
        reader.close()
