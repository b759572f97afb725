"""One grasp trial: collision check -> close (gravity off) -> gravity -> lift 10 cm -> shake.

Success means both fingers still touch the object at the end and its centre of mass has
moved less than ``max_drift`` in the hand frame since the fingers closed. The first failed
check names the outcome: collision_at_start, no_contact, slipped_during_lift or
dropped_in_shake. The trial is deterministic: the seed only sets the shake's phases.
"""

from __future__ import annotations

import logging
from collections import OrderedDict

import mujoco
import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.simulation.outcome import Rollout, TrialOutcome
from ovgrasp_studio.simulation.params import TrialParams
from ovgrasp_studio.simulation.scene import TrialScene

log = logging.getLogger(__name__)
_SCENES: "OrderedDict[tuple, TrialScene]" = OrderedDict()
_SCENE_CACHE_SIZE = 4
EARLY_EXIT_EVERY = 10        # steps between checks for an object that is already gone
EARLY_EXIT_DRIFT = 3.0       # x max_drift: past this the grasp cannot recover


def scene_for(obj: ObjectModel, params: TrialParams) -> TrialScene:
    """The compiled scene for an object, cached per process (compiling costs far more than a trial)."""
    if not isinstance(obj, ObjectModel):
        raise InvalidInputError(f"expected an ObjectModel, got {type(obj).__name__}", hint="load one with objects.library.load_object")
    if not isinstance(params, TrialParams):
        raise InvalidInputError(f"params must be TrialParams, got {type(params).__name__}")
    key = (obj.name, obj.mesh_hash, float(obj.mass), float(obj.friction), params)
    scene = _SCENES.get(key)
    if scene is None:
        scene = TrialScene.build(obj, params)
        _SCENES[key] = scene
        while len(_SCENES) > _SCENE_CACHE_SIZE:
            _SCENES.popitem(last=False)
    else:
        _SCENES.move_to_end(key)
    return scene


def check_pose(pose, what: str) -> np.ndarray:
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise InvalidInputError(f"{what} must be a finite 4x4 matrix, got shape {pose.shape}", hint="pass a homogeneous transform")
    rot = pose[:3, :3]
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-3) or np.linalg.det(rot) < 0.99 or not np.allclose(pose[3], [0, 0, 0, 1]):
        raise InvalidInputError(
            f"{what} is not a rigid transform (its rotation is not orthonormal with det +1)",
            hint="re-orthonormalise the rotation (e.g. via SVD) before simulating",
        )
    return pose


def _quat(rot: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=np.float64).ravel())
    return quat


def _axis_rot(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    rot = np.eye(3)
    rot[i, i], rot[i, j], rot[j, i], rot[j, j] = c, -s, s, c
    return rot


def _min_jerk(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u**3 * (10 - 15 * u + 6 * u * u)


class _Run:
    """The state of one trial on a scene (the scene's MjData is reset and reused)."""

    def __init__(self, scene: TrialScene, grasp: np.ndarray, object_pose: np.ndarray, seed: int, record: bool):
        self.s, self.m, self.d, self.p = scene, scene.model, scene.data, scene.params
        self.grasp, self.seed = grasp, seed
        self.record_every = max(1, int(round(1.0 / (self.p.rollout_hz * self.p.timestep)))) if record else 0
        self.frames: list[tuple] = []
        self.step_count = 0
        self.ref_com = None

        m, d = self.m, self.d
        mujoco.mj_resetData(m, d)
        m.opt.gravity[:] = 0.0
        d.qpos[scene.hand_qpos : scene.hand_qpos + 3] = grasp[:3, 3]
        d.qpos[scene.hand_qpos + 3 : scene.hand_qpos + 7] = _quat(grasp[:3, :3])
        d.qpos[scene.object_qpos : scene.object_qpos + 3] = object_pose[:3, 3]
        d.qpos[scene.object_qpos + 3 : scene.object_qpos + 7] = _quat(object_pose[:3, :3])
        d.qpos[scene.finger_qpos] = self.p.open_width / 2
        d.mocap_pos[scene.mocap_id] = grasp[:3, 3]
        d.mocap_quat[scene.mocap_id] = _quat(grasp[:3, :3])
        d.ctrl[0] = self.p.open_width
        mujoco.mj_forward(m, d)
        self._record()

    # ------------------------------------------------------------ observations
    def _pose(self, body: int) -> np.ndarray:
        pose = np.eye(4)
        pose[:3, :3] = self.d.xmat[body].reshape(3, 3)
        pose[:3, 3] = self.d.xpos[body]
        return pose

    def width(self) -> float:
        return float(self.d.qpos[self.s.finger_qpos].sum())

    def _record(self) -> None:
        if self.record_every and self.step_count % self.record_every == 0:
            self.frames.append((self.d.time, self._pose(self.s.hand_body), self._pose(self.s.object_body), self.width()))

    def object_contacts(self):
        """[(contact index, hand geom, object geom)] for contacts between the hand and the object."""
        d, s = self.d, self.s
        n = d.ncon
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        out = []
        for i in range(n):
            a, b = int(g1[i]), int(g2[i])
            if a in s.object_geoms and b in s.hand_geoms:
                out.append((i, b, a))
            elif b in s.object_geoms and a in s.hand_geoms:
                out.append((i, a, b))
        return out

    def finger_contacts(self) -> dict[str, list[int]]:
        sides: dict[str, list[int]] = {"left": [], "right": []}
        for i, hand_geom, _ in self.object_contacts():
            side = self.s.geom_side.get(hand_geom)
            if side is not None:
                sides[side].append(i)
        return sides

    def object_com_in_hand(self) -> np.ndarray:
        rot = self.d.xmat[self.s.hand_body].reshape(3, 3)
        return rot.T @ (self.d.xipos[self.s.object_body] - self.d.xpos[self.s.hand_body])

    def drift(self) -> float:
        return float(np.linalg.norm(self.object_com_in_hand() - self.ref_com))

    def held(self) -> bool:
        contacts = self.finger_contacts()
        return bool(contacts["left"] and contacts["right"]) and self.drift() < self.p.max_drift

    def gone(self) -> bool:
        """The object is lost beyond recovery: no finger touches it, or it has moved far."""
        contacts = self.finger_contacts()
        return not (contacts["left"] or contacts["right"]) or self.drift() > EARLY_EXIT_DRIFT * self.p.max_drift

    def finger_touch(self) -> tuple[tuple, tuple]:
        """(parts, points) per finger (left, right), None for a finger touching nothing.

        parts: the labelled part under the finger's strongest contact. points: the finger's
        centre of pressure (contact positions weighted by normal force), object frame, rounded
        to 0.1 mm; a flat pad on a flat face makes several near-equal contacts, and their
        force-weighted mean is stable where the strongest one is not.
        """
        force = np.zeros(6)
        strongest, centres, sides = [], [], []
        for side, indices in self.finger_contacts().items():
            if not indices:
                continue
            normal = []
            for i in indices:
                mujoco.mj_contactForce(self.m, self.d, i, force)
                normal.append(max(force[0], 0.0))
            pos = self.d.contact.pos[indices]
            weights = np.asarray(normal) if sum(normal) > 0 else np.ones(len(indices))
            strongest.append(pos[int(np.argmax(normal))].copy())
            centres.append(weights @ pos / weights.sum())
            sides.append(side)
        if not sides:
            return (None, None), (None, None)
        obj = self._pose(self.s.object_body)
        local = (np.asarray(strongest + centres) - obj[:3, 3]) @ obj[:3, :3]
        names = dict(zip(sides, self.s.label_parts(local[:len(sides)])))
        where = {side: tuple(round(float(x), 4) for x in p) for side, p in zip(sides, local[len(sides):])}
        return (names.get("left"), names.get("right")), (where.get("left"), where.get("right"))

    # ------------------------------------------------------------ motion
    def advance(self, seconds: float, mocap=None, stop=None, ctrl=None) -> bool:
        """Step for ``seconds``; mocap(t) -> (pos, rot) moves the target, ctrl(t) the servo target.

        Returns False if stop() fired (checked every EARLY_EXIT_EVERY steps).
        """
        steps = int(round(seconds / self.p.timestep))
        t0 = self.d.time
        for k in range(steps):
            if ctrl is not None:
                self.d.ctrl[0] = ctrl(self.d.time - t0 + self.p.timestep)
            if mocap is not None:
                pos, rot = mocap(self.d.time - t0 + self.p.timestep)
                self.d.mocap_pos[self.s.mocap_id] = pos
                self.d.mocap_quat[self.s.mocap_id] = _quat(rot)
            mujoco.mj_step(self.m, self.d)
            self.step_count += 1
            self._record()
            if stop is not None and (k + 1) % EARLY_EXIT_EVERY == 0 and stop():
                return False
        return True

    def rollout(self) -> Rollout | None:
        if not self.record_every:
            return None
        if self.frames[-1][0] != self.d.time:
            self.frames.append((self.d.time, self._pose(self.s.hand_body), self._pose(self.s.object_body), self.width()))
        times, hands, objects, widths = zip(*self.frames)
        return Rollout(
            times=np.asarray(times, np.float64),
            hand_poses=np.asarray(hands, np.float32),
            object_poses=np.asarray(objects, np.float32),
            width=np.asarray(widths, np.float32),
        )


def _start_collision(run: _Run) -> str | None:
    """A sentence naming the deepest hand/object overlap beyond tolerance, or None."""
    worst = None
    for i, hand_geom, obj_geom in run.object_contacts():
        dist = float(run.d.contact.dist[i])
        if dist < -run.p.start_penetration_tol and (worst is None or dist < worst[0]):
            worst = (dist, hand_geom, obj_geom)
    if worst is None:
        return None
    dist, hand_geom, obj_geom = worst
    return f"{run.s.geom_name(hand_geom)} penetrates {run.s.geom_name(obj_geom)} by {-dist * 1000:.1f} mm at the start"


def _simulate(run: _Run) -> tuple[str, float, tuple, str]:
    """(reason, drift, touch, detail); touch = Run.finger_touch() right after closing."""
    p = run.p
    detail = _start_collision(run)
    if detail is not None:
        return "collision_at_start", 0.0, ((None, None), (None, None)), detail

    # close onto whatever is between the pads: the target sweeps to 0 at a finite speed, then
    # stays there, so the servo squeezes with its full force on anything wider than 7 mm
    run.advance(p.close_time, ctrl=lambda t: p.open_width * max(0.0, 1.0 - t / p.close_ramp_time))
    touch = run.finger_touch()
    contacts = run.finger_contacts()
    if not (contacts["left"] and contacts["right"]):
        touching = [side for side in ("left", "right") if contacts[side]]
        what = f"only the {touching[0]} finger touches" if touching else "neither finger touches"
        return "no_contact", 0.0, touch, f"{what} the object after closing (width {run.width() * 1000:.1f} mm)"
    run.ref_com = run.object_com_in_hand()

    run.m.opt.gravity[:] = (0.0, 0.0, -p.gravity)
    start = run.grasp[:3, 3].copy()
    rot0 = run.grasp[:3, :3].copy()
    up = np.array([0.0, 0.0, 1.0])
    lifted = start + up * p.lift_height
    ok = run.advance(p.settle_time, stop=run.gone)
    ok = ok and run.advance(p.lift_time, mocap=lambda t: (start + up * p.lift_height * _min_jerk(t / p.lift_time), rot0), stop=run.gone)
    if not (ok and run.held()):
        return "slipped_during_lift", run.drift(), touch, _why_lost(run, "during the lift")

    rng = np.random.default_rng(run.seed)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=4)
    omega = 2.0 * np.pi * p.shake_freq

    def shake(t):
        envelope = np.sin(np.pi * min(t / p.shake_time, 1.0)) ** 2   # starts and ends at rest
        wave = envelope * np.sin(omega * t + phase)
        pos = lifted + p.shake_amplitude * np.array([wave[0], wave[1], 0.0])
        # wobble about the grasp axis (y, resisted only by torsional friction) and about x
        rot = rot0 @ _axis_rot(1, p.shake_angle * wave[2]) @ _axis_rot(0, p.shake_angle * wave[3])
        return pos, rot

    ok = run.advance(p.shake_time, mocap=shake, stop=run.gone)
    ok = ok and run.advance(p.hold_time, stop=run.gone)
    if not (ok and run.held()):
        return "dropped_in_shake", run.drift(), touch, _why_lost(run, "in the shake")
    return "success", run.drift(), touch, f"held: the object moved {run.drift() * 1000:.1f} mm in the hand"


def _why_lost(run: _Run, when: str) -> str:
    contacts = run.finger_contacts()
    lost = [side for side in ("left", "right") if not contacts[side]]
    if lost:
        return f"the {' and '.join(lost)} finger{'s' if len(lost) > 1 else ''} lost contact {when}"
    return f"the object moved {run.drift() * 1000:.1f} mm in the hand {when} (limit {run.p.max_drift * 1000:.0f} mm)"


def run_trial(
    obj: ObjectModel,
    grasp,
    *,
    object_pose=None,
    seed: int = 0,
    record: bool = False,
    params: TrialParams = TrialParams(),
) -> TrialOutcome:
    """Simulate one grasp (a 4x4 hand pose, world frame) on obj placed at object_pose (default identity)."""
    grasp = check_pose(grasp, "grasp pose")
    object_pose = np.eye(4) if object_pose is None else check_pose(object_pose, "object pose")
    run = _Run(scene_for(obj, params), grasp, object_pose, int(seed), record)
    reason, drift, (parts, points), detail = _simulate(run)
    if run.d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
        # MuJoCo reset the diverged state mid-trial (never seen in calibration): say so
        log.warning("trial of %s (seed %d) diverged and was reset by MuJoCo", obj.name, seed)
        detail += " (the simulation diverged and MuJoCo reset it)"
    return TrialOutcome(
        success=reason == "success",
        reason=reason,
        drift_m=round(float(drift), 9),
        finger_parts=parts,
        finger_points=points,
        detail=detail,
        seed=int(seed),
        rollout=run.rollout(),
    )
