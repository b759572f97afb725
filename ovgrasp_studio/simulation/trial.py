"""One grasp trial. Protocol 2 (the default; docs/simulation.md):

    the object rests on the table under gravity -> the open hand comes in along its approach
    axis from 10 cm back -> close -> lift 10 cm -> shake -> hold 0.5 s

Success means both fingers still touch the object at the end, its centre of mass has moved
less than ``max_drift`` and it has turned less than ``max_rotation_deg`` in the hand frame
since the fingers closed. The first failed check names the outcome: collision_at_start,
approach_collision, no_contact, knocked_over, slipped_during_lift or dropped_in_shake.
Protocol 1 (``TrialParams.v1()``) is the older trial, kept for comparisons: no table, gravity
off while closing, the hand teleported to the grasp, drift judged at the centre of mass, 0.1 s
hold. The trial is deterministic: the seed only sets the shake's phases (and, when
``noise_m``/``noise_deg`` are set, the execution error).
"""

from __future__ import annotations

import logging
from collections import OrderedDict

import mujoco
import numpy as np

from ovgrasp_studio import gripper
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.simulation.outcome import Rollout, TrialOutcome
from ovgrasp_studio.simulation.params import TrialParams
from ovgrasp_studio.simulation.scene import TrialScene

log = logging.getLogger(__name__)
_SCENES: "OrderedDict[tuple, TrialScene]" = OrderedDict()
_SCENE_CACHE_SIZE = 4
EARLY_EXIT_EVERY = 10        # steps between checks for an object that is already gone
EARLY_EXIT_DRIFT = 3.0       # x max_drift (and x max_rotation_deg): past this the grasp cannot recover
APPROACH_SPEED = 0.4         # m/s: only the rollout's clock for the approach (the sweep is kinematic)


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
    if pose.shape != (4, 4):
        raise InvalidInputError(f"{what} must be a 4x4 matrix, got shape {pose.shape}", hint="pass a homogeneous transform")
    if not np.isfinite(pose).all():        # its own message: a NaN pose has the right shape
        raise InvalidInputError(f"{what} holds NaN or infinite values", hint="drop or fix the non-finite pose first")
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
    c, s = float(np.cos(angle)), float(np.sin(angle))   # the same entries as before, built in one go
    if axis == 0:
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == 1:
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rotation_deg(rot: np.ndarray) -> float:
    """The angle (deg) of a rotation matrix."""
    return float(np.degrees(np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0))))


def executed_grasp(grasp: np.ndarray, params: TrialParams, seed: int) -> np.ndarray:
    """The grasp the hand executes: the commanded one, moved by the execution noise (if any).

    Up to +-noise_m along each hand axis and +-noise_deg about a uniformly random axis (hand
    frame), drawn from the seed on a stream of its own (the shake's phases do not change)."""
    if not (params.noise_m or params.noise_deg):
        return grasp
    rng = np.random.default_rng((int(seed) % 2**63, 16))
    offset = rng.uniform(-params.noise_m, params.noise_m, size=3)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = np.radians(rng.uniform(-params.noise_deg, params.noise_deg))
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    noise = np.eye(4)
    noise[:3, :3] = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    noise[:3, 3] = offset
    return grasp @ noise


def _min_jerk(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u**3 * (10 - 15 * u + 6 * u * u)


class _Run:
    """The state of one trial on a scene (the scene's MjData is reset and reused)."""

    def __init__(self, scene: TrialScene, grasp: np.ndarray, object_pose: np.ndarray, seed: int, record: bool):
        self.s, self.m, self.d, self.p = scene, scene.model, scene.data, scene.params
        self.v2 = self.p.protocol >= 2
        self.commanded = grasp
        self.grasp = executed_grasp(grasp, self.p, seed) if self.v2 else grasp
        self.seed = seed
        self.record_every = max(1, int(round(1.0 / (self.p.rollout_hz * self.p.timestep)))) if record else 0
        self.frames: list[tuple] = []
        self.step_count = 0
        self.ref_com = None
        self.ref_rot = None

        m, d = self.m, self.d
        mujoco.mj_resetData(m, d)
        m.opt.gravity[:] = (0.0, 0.0, -self.p.gravity) if self.v2 else 0.0
        if scene.table_geom >= 0:
            # the table top goes under the object's lowest point: it rests there from the start
            world = scene.object_vertices @ object_pose[:3, :3].T + object_pose[:3, 3]
            self.table_z = float(world[:, 2].min())
            d.mocap_pos[scene.table_mocap] = (object_pose[0, 3], object_pose[1, 3], self.table_z)
        d.qpos[scene.object_qpos : scene.object_qpos + 3] = object_pose[:3, 3]
        d.qpos[scene.object_qpos + 3 : scene.object_qpos + 7] = _quat(object_pose[:3, :3])
        d.qpos[scene.finger_qpos] = self.p.open_width / 2
        d.ctrl[0] = self.p.open_width
        self.place_hand(self.grasp)
        mujoco.mj_forward(m, d)
        if not self.v2:
            self._record()

    def place_hand(self, pose: np.ndarray) -> None:
        """Put the hand (and its mocap target) at a pose, at rest."""
        s, d = self.s, self.d
        d.qpos[s.hand_qpos : s.hand_qpos + 3] = pose[:3, 3]
        d.qpos[s.hand_qpos + 3 : s.hand_qpos + 7] = _quat(pose[:3, :3])
        d.mocap_pos[s.mocap_id] = pose[:3, 3]
        d.mocap_quat[s.mocap_id] = _quat(pose[:3, :3])

    # ------------------------------------------------------------ observations
    def _pose(self, body: int) -> np.ndarray:
        pose = np.eye(4)
        pose[:3, :3] = self.d.xmat[body].reshape(3, 3)
        pose[:3, 3] = self.d.xpos[body]
        return pose

    def width(self) -> float:
        return float(self.d.qpos[self.s.finger_qpos].sum())

    def _record(self, force: bool = False) -> None:
        if self.record_every and (force or self.step_count % self.record_every == 0):
            self.frames.append((self.d.time, self._pose(self.s.hand_body), self._pose(self.s.object_body), self.width()))

    def object_contacts(self, others=None):
        """[(contact index, hand geom, other geom)] for contacts between the hand and the object
        (or the geoms in ``others``)."""
        d, s = self.d, self.s
        others = s.object_geoms if others is None else others
        n = d.ncon
        if n == 0:
            return []
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        hand = s.hand_mask
        if not (hand[g1] | hand[g2]).any():      # most steps of a lost or rejected grasp: no hand contact
            return []
        out = []
        for i in np.flatnonzero(hand[g1] | hand[g2]).tolist():
            a, b = int(g1[i]), int(g2[i])
            if a in others and b in s.hand_geoms:
                out.append((i, b, a))
            elif b in others and a in s.hand_geoms:
                out.append((i, a, b))
        return out

    def obstacles(self) -> frozenset:
        """What the hand must not touch on its way in: the object and (protocol 2) the table."""
        return self.s.object_geoms | ({self.s.table_geom} if self.s.table_geom >= 0 else frozenset())

    def object_pose_in_hand(self) -> tuple[np.ndarray, np.ndarray]:
        """(CoM position, rotation) of the object in the hand frame."""
        rot = self.d.xmat[self.s.hand_body].reshape(3, 3)
        obj_rot = self.d.xmat[self.s.object_body].reshape(3, 3)
        return rot.T @ (self.d.xipos[self.s.object_body] - self.d.xpos[self.s.hand_body]), rot.T @ obj_rot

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

    def rotation(self) -> float:
        """Degrees the object has turned in the hand frame since the fingers closed."""
        _, rot = self.object_pose_in_hand()
        return _rotation_deg(self.ref_rot.T @ rot)

    def turned(self, factor: float = 1.0) -> bool:
        """Protocol 2 judges rotation in the hand too (protocol 1 saw only the centre's drift)."""
        return self.v2 and self.rotation() > factor * self.p.max_rotation_deg

    def held(self) -> bool:
        contacts = self.finger_contacts()
        return bool(contacts["left"] and contacts["right"]) and self.drift() < self.p.max_drift and not self.turned()

    def gone(self) -> bool:
        """The object is lost beyond recovery: no finger touches it, or it has moved or turned far."""
        contacts = self.finger_contacts()
        return (not (contacts["left"] or contacts["right"]) or self.drift() > EARLY_EXIT_DRIFT * self.p.max_drift
                or self.turned(EARLY_EXIT_DRIFT))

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


def _deepest(run: _Run, others, tol: float):
    """(depth m, hand geom, other geom) of the deepest hand contact with ``others`` beyond tol, or None."""
    worst = None
    for i, hand_geom, other in run.object_contacts(others):
        dist = float(run.d.contact.dist[i])
        if dist < -tol and (worst is None or dist < -worst[0]):
            worst = (-dist, hand_geom, other)
    return worst


def _start_collision(run: _Run) -> str | None:
    """A sentence naming the deepest hand/object (or hand/table) overlap beyond tolerance, or None."""
    worst = _deepest(run, run.obstacles(), run.p.start_penetration_tol)
    if worst is None:
        return None
    depth, hand_geom, other = worst
    return f"{run.s.geom_name(hand_geom)} penetrates {run.s.geom_name(other)} by {depth * 1000:.1f} mm at the start"


def _approach(run: _Run) -> str | None:
    """Protocol 2: sweep the open hand in along its approach axis (hand +z) from
    approach_distance back to the grasp, approach_step apart; a sentence naming the first
    touch of the object or the table (deeper than start_penetration_tol, the tolerance the
    grasp pose itself gets), or None. The object rests on the table and nothing touches it
    before the hand does, so a kinematic sweep decides exactly what stepping would."""
    p, s, m, d = run.p, run.s, run.m, run.d
    n = int(round(p.approach_distance / p.approach_step))
    back = -run.grasp[:3, 2]
    every = max(1, int(round(APPROACH_SPEED / (p.rollout_hz * p.approach_step)))) if run.record_every else 0
    obstacles = run.obstacles()
    pose = run.grasp.copy()
    for k in range(n, 0, -1):
        dist = k * p.approach_step
        pose[:3, 3] = run.grasp[:3, 3] + back * dist
        run.place_hand(pose)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        d.time = (n - k) * p.approach_step / APPROACH_SPEED
        if every and (n - k) % every == 0:
            run._record(force=True)
        worst = _deepest(run, obstacles, p.start_penetration_tol)
        if worst is not None:
            depth, hand_geom, other = worst
            what = "the table" if other == s.table_geom else s.geom_name(other)
            detail = (f"{s.geom_name(hand_geom)} touches {what} {dist * 100:.1f} cm before the grasp on the way in "
                      f"(by {depth * 1000:.1f} mm)")
            run._record(force=True)
            return detail        # the hand stays where it touched (the rollout ends there)
    run.place_hand(run.grasp)
    d.time = n * p.approach_step / APPROACH_SPEED
    mujoco.mj_forward(m, d)
    return None


def _knocked_over(run: _Run, start_rot: np.ndarray) -> tuple[str | None, float]:
    """Protocol 2: did the closing fingers tip the object over? (detail, tilt deg).

    Tilt is the angle its upright axis (the object direction that pointed up at the start)
    turned while the fingers closed. Spinning it about the vertical or sliding it on the table
    is not tilting: it costs friction against the table now, and whether the grasp still holds
    is for the lift to tell (a bowl spun on its rim is the same bowl)."""
    rel = run.d.xmat[run.s.object_body].reshape(3, 3) @ start_rot.T
    tilt = float(np.degrees(np.arccos(np.clip(rel[2, 2], -1.0, 1.0))))
    if tilt > run.p.max_rotation_deg:
        return f"the closing fingers tipped the object {tilt:.0f} deg over (limit {run.p.max_rotation_deg:.0f} deg)", tilt
    return None, tilt


def _simulate(run: _Run) -> tuple[str, float, float, tuple, str]:
    """(reason, drift, rotation, touch, detail); touch = Run.finger_touch() right after closing."""
    p = run.p
    none = ((None, None), (None, None))
    detail = _start_collision(run)
    if detail is not None:
        if run.v2:
            run._record(force=True)
        return "collision_at_start", 0.0, 0.0, none, detail
    if run.v2:
        detail = _approach(run)
        if detail is not None:
            return "approach_collision", 0.0, 0.0, none, detail
        run._record(force=True)
    start_rot = run.d.xmat[run.s.object_body].reshape(3, 3).copy()

    # close onto whatever is between the pads: the target sweeps to 0 at a finite speed, then
    # stays there, so the servo squeezes with its full force on anything wider than 7 mm
    run.advance(p.close_time, ctrl=lambda t: p.open_width * max(0.0, 1.0 - t / p.close_ramp_time))
    touch = run.finger_touch()
    contacts = run.finger_contacts()
    if not (contacts["left"] and contacts["right"]):
        touching = [side for side in ("left", "right") if contacts[side]]
        what = f"only the {touching[0]} finger touches" if touching else "neither finger touches"
        return "no_contact", 0.0, 0.0, touch, f"{what} the object after closing (width {run.width() * 1000:.1f} mm)"
    if run.v2:
        detail, tilt = _knocked_over(run, start_rot)
        if detail is not None:
            return "knocked_over", 0.0, tilt, touch, detail
    run.ref_com, run.ref_rot = run.object_pose_in_hand()

    run.m.opt.gravity[:] = (0.0, 0.0, -p.gravity)
    start = run.grasp[:3, 3].copy()
    rot0 = run.grasp[:3, :3].copy()
    up = np.array([0.0, 0.0, 1.0])
    lifted = start + up * p.lift_height
    ok = run.advance(p.settle_time, stop=run.gone)
    ok = ok and run.advance(p.lift_time, mocap=lambda t: (start + up * p.lift_height * _min_jerk(t / p.lift_time), rot0), stop=run.gone)
    if not (ok and run.held()):
        return "slipped_during_lift", run.drift(), run.rotation(), touch, _why_lost(run, "during the lift")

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
        return "dropped_in_shake", run.drift(), run.rotation(), touch, _why_lost(run, "in the shake")
    turned = f" and turned {run.rotation():.1f} deg" if run.v2 else ""
    return "success", run.drift(), run.rotation(), touch, f"held: the object moved {run.drift() * 1000:.1f} mm{turned} in the hand"


def _why_lost(run: _Run, when: str) -> str:
    contacts = run.finger_contacts()
    lost = [side for side in ("left", "right") if not contacts[side]]
    if lost:
        return f"the {' and '.join(lost)} finger{'s' if len(lost) > 1 else ''} lost contact {when}"
    if run.drift() >= run.p.max_drift:
        return f"the object moved {run.drift() * 1000:.1f} mm in the hand {when} (limit {run.p.max_drift * 1000:.0f} mm)"
    return f"the object turned {run.rotation():.0f} deg in the hand {when} (limit {run.p.max_rotation_deg:.0f} deg)"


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
    reason, drift, rotation, (parts, points), detail = _simulate(run)
    if run.grasp is not grasp:
        detail += " (executed with noise: tcp off by {:.1f} mm, turned {:.1f} deg)".format(
            1000 * float(np.linalg.norm(run.grasp[:3, :3] @ [0, 0, gripper.TCP_Z] + run.grasp[:3, 3]
                                        - grasp[:3, :3] @ [0, 0, gripper.TCP_Z] - grasp[:3, 3])),
            _rotation_deg(grasp[:3, :3].T @ run.grasp[:3, :3]))
    if run.d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
        # MuJoCo reset the diverged state mid-trial (never seen in calibration): say so
        log.warning("trial of %s (seed %d) diverged and was reset by MuJoCo", obj.name, seed)
        detail += " (the simulation diverged and MuJoCo reset it)"
    return TrialOutcome(
        success=reason == "success",
        reason=reason,
        drift_m=round(float(drift), 9),
        rotation_deg=round(float(rotation), 6),
        protocol=params.protocol,
        finger_parts=parts,
        finger_points=points,
        detail=detail,
        seed=int(seed),
        rollout=run.rollout(),
    )
