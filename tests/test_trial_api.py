"""The trial's contract: records, determinism, frames, rollouts, batches, the scene's build."""

import json
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from ovgrasp_studio import gripper
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.simulation import REASONS, Rollout, TrialOutcome, TrialParams, run_trial, run_trials
from ovgrasp_studio.simulation.trial import APPROACH_SPEED, scene_for


def narrow(box) -> np.ndarray:
    lo, hi = box.mesh.bounds
    return np.eye(3)[int(np.argmin((hi - lo)[:2]))]


def top_grasp(box, dx=0.0) -> np.ndarray:
    hi = box.mesh.bounds[1]
    along = np.eye(3)[1 - int(np.argmax(narrow(box)[:2]))]
    return gripper.pose_from_tcp(along * dx + [0, 0, hi[2] - 0.015], [0, 0, -1], narrow(box))


def yaw_pose(angle, t):
    pose = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    pose[:2, :2] = [[c, -s], [s, c]]
    pose[:3, 3] = t
    return pose


def test_outcome_round_trips_through_json(box):
    outcome = run_trial(box, top_grasp(box), record=True)
    text = json.dumps(outcome.to_dict(), allow_nan=False)
    back = TrialOutcome.from_dict(json.loads(text))
    assert back == outcome
    assert isinstance(back.rollout, Rollout)
    plain = replace(outcome, rollout=None)
    assert TrialOutcome.from_dict(json.loads(json.dumps(plain.to_dict()))) == plain


def test_outcome_rejects_inconsistent_records():
    with pytest.raises(InvalidInputError):
        TrialOutcome(success=True, reason="no_contact", drift_m=0.0, finger_parts=(None, None))
    with pytest.raises(InvalidInputError):
        TrialOutcome(success=False, reason="exploded", drift_m=0.0, finger_parts=(None, None))
    with pytest.raises(InvalidInputError):
        TrialOutcome.from_dict({"success": True, "reason": "success"})
    with pytest.raises(InvalidInputError, match="finger_points"):
        TrialOutcome(success=False, reason="no_contact", drift_m=0.0, finger_parts=("a", None),
                     finger_points=((0.0, 0.0), None))


def test_outcomes_written_before_contact_positions_still_read():
    legacy = {"success": True, "reason": "success", "drift_m": 0.001, "finger_parts": ["lid", "lid"]}
    outcome = TrialOutcome.from_dict(legacy)
    assert outcome.finger_points == (None, None)
    assert outcome.to_dict()["finger_points"] == [None, None]
    # protocol 2 appended two reasons; the first five (and their codes) are protocol 1's
    assert REASONS == ("success", "collision_at_start", "no_contact", "slipped_during_lift", "dropped_in_shake",
                       "approach_collision", "knocked_over")
    assert outcome.protocol == 1 and outcome.rotation_deg == 0.0      # written before protocol 2


def test_same_seed_same_outcome_even_after_other_trials(box):
    grasp = top_grasp(box, dx=0.03)
    first = run_trial(box, grasp, seed=5)
    run_trial(box, top_grasp(box), seed=1)          # reuses and resets the cached scene
    run_trial(box, gripper.pose_from_tcp([1, 1, 1], [0, 0, -1], [0, 1, 0]))
    again = run_trial(box, grasp, seed=5)
    assert again.to_dict() == first.to_dict()
    assert first.success


def test_the_seed_changes_only_the_shake(box):
    # a solid grasp holds whatever the shake's phases; the drift differs a little
    outcomes = [run_trial(box, top_grasp(box), seed=s) for s in range(3)]
    assert all(o.success for o in outcomes)
    assert len({o.drift_m for o in outcomes}) > 1


def test_outcome_follows_the_object_when_it_is_moved(box):
    grasp_in_object = top_grasp(box, dx=0.02).astype(np.float64)
    here = run_trial(box, grasp_in_object)
    place = yaw_pose(0.7, [0.3, -0.2, 0.05])
    there = run_trial(box, place @ grasp_in_object, object_pose=place)
    assert there.reason == here.reason == "success"
    assert there.finger_parts == here.finger_parts
    np.testing.assert_allclose(there.finger_points, here.finger_points, atol=2e-3)   # object frame
    assert there.drift_m == pytest.approx(here.drift_m, abs=2e-3)


def test_rollout_records_close_lift_and_shake(box):
    grasp = top_grasp(box)
    outcome = run_trial(box, grasp, record=True)
    roll = outcome.rollout
    p = TrialParams()
    assert roll is not None and outcome.success
    # protocol 2: the open hand first comes in along its approach axis from approach_distance back
    approach = p.approach_distance / APPROACH_SPEED
    duration = approach + p.close_time + p.settle_time + p.lift_time + p.shake_time + p.hold_time
    assert roll.times[0] == 0.0 and roll.times[-1] == pytest.approx(duration, abs=p.timestep)
    steps = np.diff(roll.times)
    assert np.all(steps > 0) and np.median(steps) == pytest.approx(1 / p.rollout_hz, rel=0.1)
    back = grasp.copy()
    back[:3, 3] -= grasp[:3, 2] * p.approach_distance
    np.testing.assert_allclose(roll.hand_poses[0], back, atol=1e-6)
    at_grasp = int(np.argmin(np.abs(roll.times - approach)))
    np.testing.assert_allclose(roll.hand_poses[at_grasp], grasp, atol=1e-6)
    assert roll.width[0] == pytest.approx(p.open_width, abs=1e-6)
    assert roll.width[-1] == pytest.approx(box.meta["dims"]["narrow_side"], abs=0.003)   # pads on the lid
    lift = roll.hand_poses[-1, :3, 3] - grasp[:3, 3]
    np.testing.assert_allclose(lift, [0, 0, p.lift_height], atol=0.003)
    object_lift = roll.object_poses[-1, 2, 3] - roll.object_poses[0, 2, 3]
    assert object_lift == pytest.approx(p.lift_height, abs=0.01)
    assert run_trial(box, grasp).rollout is None


def test_failed_trials_record_why(box):
    air = run_trial(box, gripper.pose_from_tcp([0.4, 0, 0.4], [0, 0, -1], [0, 1, 0]), record=True)
    assert air.reason == "no_contact" and air.rollout is not None
    assert air.rollout.width[-1] < 0.002                 # closed on nothing
    deep = run_trial(box, gripper.pose_from_tcp([0, 0, 0.0], [0, 0, -1], narrow(box)))
    assert deep.reason == "collision_at_start" and deep.drift_m == 0.0


def test_start_collision_agrees_with_the_gripper_boxes(box):
    surface, _, _ = box.sample_surface(20000, seed=1)
    good, deep = top_grasp(box), gripper.pose_from_tcp([0, 0, 0.01], [0, 0, -1], narrow(box))
    counts = gripper.points_in_hand(np.stack([good, deep]), surface)
    assert counts[0] == 0 and counts[1] > 0
    assert run_trial(box, good).reason != "collision_at_start"
    assert run_trial(box, deep).reason == "collision_at_start"


def test_scene_hand_matches_gripper_geometry(box):
    """The simulated hand is built from gripper.py: same boxes at the same places."""
    params = TrialParams()
    scene = scene_for(box, params)
    m, d = scene.model, scene.data
    pose = yaw_pose(0.4, [0.1, 0.2, 0.3]) @ np.array(
        [[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)
    width = 0.05
    mujoco.mj_resetData(m, d)
    d.qpos[scene.hand_qpos:scene.hand_qpos + 3] = pose[:3, 3]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, pose[:3, :3].ravel())
    d.qpos[scene.hand_qpos + 3:scene.hand_qpos + 7] = quat
    d.qpos[scene.finger_qpos] = width / 2
    mujoco.mj_forward(m, d)
    for box_geom in gripper.hand_boxes(width):
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, box_geom.name)
        assert gid >= 0, box_geom.name
        np.testing.assert_allclose(d.geom_xpos[gid], pose[:3, :3] @ box_geom.center + pose[:3, 3], atol=1e-9)
        np.testing.assert_allclose(m.geom_size[gid], box_geom.half_extents, atol=1e-9)


def test_scene_follows_the_proven_hand_recipe(box):
    m = scene_for(box, TrialParams()).model
    weld = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, "hand_weld")
    np.testing.assert_array_equal(m.eq_data[weld][:11], [0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1])
    for side in ("left", "right"):
        joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{side}_finger_joint")
        assert m.dof_armature[m.jnt_dofadr[joint]] == pytest.approx(0.1)
    np.testing.assert_allclose(m.actuator_forcerange[0], [-70, 70])
    hand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hand")
    assert m.body_gravcomp[hand] == 1.0
    assert m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")] == pytest.approx(box.mass)
    object_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")]
    assert object_geoms and all(m.geom_friction[g][0] == pytest.approx(box.friction) for g in object_geoms)
    assert m.geom_solimp.shape[1] == 5


def test_bad_input_says_what_was_wrong(box):
    with pytest.raises(InvalidInputError):
        run_trial(box, np.eye(3))
    with pytest.raises(InvalidInputError):
        run_trial(box, np.diag([2.0, 1.0, 1.0, 1.0]))        # not a rotation
    with pytest.raises(InvalidInputError):
        run_trial(box, np.full((4, 4), np.nan))
    with pytest.raises(InvalidInputError):
        run_trial(box, top_grasp(box), object_pose=np.zeros((4, 4)))
    with pytest.raises(InvalidInputError):
        TrialParams(open_width=0.2)
    with pytest.raises(InvalidInputError):
        TrialParams(timestep=0.01)                            # contact solref below 2 timesteps
    with pytest.raises(InvalidInputError):
        TrialParams.from_dict({"shake_strength": 2})
    assert TrialParams.from_dict(TrialParams().to_dict()) == TrialParams()


def test_batch_matches_single_trials_in_order(box):
    grasps = np.stack([top_grasp(box, dx) for dx in (-0.04, 0.0, 0.04)]
                      + [gripper.pose_from_tcp([0.5, 0, 0.5], [0, 0, -1], [0, 1, 0])])
    seeds = [3, 1, 4, 1]
    parallel = run_trials(box, grasps, seeds=seeds, workers=2, progress=False)
    serial = [run_trial(box, g, seed=s) for g, s in zip(grasps, seeds)]
    assert [o.to_dict() for o in parallel] == [o.to_dict() for o in serial]
    assert [o.reason for o in parallel][-1] == "no_contact"
    assert run_trials(box, np.zeros((0, 4, 4)), progress=False) == []
    with pytest.raises(InvalidInputError):
        run_trials(box, grasps, seeds=[1, 2], progress=False)
    with pytest.raises(InvalidInputError):
        run_trials(box, grasps, workers=0, progress=False)


def test_batch_records_rollouts_and_shows_progress(box, capsys, monkeypatch):
    import io

    outcomes = run_trials(box, np.stack([top_grasp(box)] * 2), workers=1, record=True, progress=True)
    assert all(o.rollout is not None for o in outcomes)
    assert capsys.readouterr().err == ""                    # stderr is no terminal here: no bar in the log

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    terminal = Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    run_trials(box, np.stack([top_grasp(box)]), workers=1, progress=True)
    assert "simulating box/000" in terminal.getvalue()
