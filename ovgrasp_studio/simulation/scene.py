"""The MuJoCo grasp scene, built with MjSpec: the object (on a table in protocol 2) and a free Panda hand.

World frame: +z up, gravity along -z (protocol 2: from the start; protocol 1: switched on by
the trial after closing).
Bodies:
    hand_target  mocap body the trial moves (a mocap body has no velocity, so it never
                 drags the object; the hand follows it through a weld)
    hand         free body, gravity-compensated, frame = the hand frame of ovgrasp_studio.gripper
    left_finger / right_finger  slide joints along the hand's +y / -y, coupled by an equality,
                 driven together by one position servo on their summed opening (the width)
    object       free body in the object frame, one mesh geom per convex part
    table        (protocol 2) a mocap body holding a box geom; the trial puts its top under
                 the object's lowest point

Collision bits: hand geoms (contype 1, conaffinity 2) only touch object geoms (contype 2,
conaffinity 1) and the table (contype 4, conaffinity 3), so the hand never collides with itself. Object geoms have priority 1: the
contact's friction and condim come from the object (its friction, plus the calibrated
torsional and rolling friction).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ovgrasp_studio import gripper
from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.objects.collision import convex_parts
from ovgrasp_studio.objects.model import ObjectModel
from ovgrasp_studio.simulation.params import TrialParams

HAND_BITS = dict(contype=1, conaffinity=2)
OBJECT_BITS = dict(contype=2, conaffinity=1)
TABLE_BITS = dict(contype=4, conaffinity=3)      # touches the hand and the object
TABLE_HALF = (0.5, 0.5, 0.02)                    # m: a 1 m square top, 4 cm thick
WELD_DATA = [0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1]   # anchor, relative pos, relative quat, torquescale (facts.md)


def object_hulls(obj: ObjectModel) -> list[trimesh.Trimesh]:
    """The convex pieces MuJoCo collides with (CoACD, cached on disk by objects.collision)."""
    return convex_parts(obj)


def _add_box(body, box: gripper.HandBox, name: str, params: TrialParams, offset=(0.0, 0.0, 0.0), rgba=(0.8, 0.8, 0.8, 1)):
    geom = body.add_geom()
    geom.name = name
    geom.type = mujoco.mjtGeom.mjGEOM_BOX
    geom.size = box.half_extents
    geom.pos = box.center - np.asarray(offset)
    geom.contype, geom.conaffinity = HAND_BITS["contype"], HAND_BITS["conaffinity"]
    geom.condim = 4
    geom.solref = params.contact_solref
    geom.solimp = params.contact_solimp
    geom.rgba = rgba
    return geom


def _add_hand(spec: mujoco.MjSpec, params: TrialParams) -> None:
    target = spec.worldbody.add_body()
    target.name = "hand_target"
    target.mocap = True

    hand = spec.worldbody.add_body()
    hand.name = "hand"
    hand.gravcomp = 1.0
    hand.explicitinertial = True
    hand.mass = gripper.HAND_MASS
    hand.ipos = [-0.01, 0.0, 0.03]
    hand.inertia = [0.001, 0.0025, 0.0017]
    hand.add_freejoint().name = "hand_free"
    for box in gripper.palm_boxes():
        _add_box(hand, box, box.name, params, rgba=(0.9, 0.9, 0.9, 1))

    # Finger-local geometry is the left finger's at width 0; the right finger body is
    # turned 180 degrees about z, which mirrors the same boxes onto -y.
    local = [b for b in gripper.finger_boxes(0.0) if b.finger == "left"]
    for side, quat in (("left", [1, 0, 0, 0]), ("right", [0, 0, 0, 1])):
        finger = hand.add_body()
        finger.name = f"{side}_finger"
        finger.pos = [0, 0, gripper.FINGER_JOINT_Z]
        finger.quat = quat
        finger.gravcomp = 1.0
        finger.explicitinertial = True
        finger.mass = gripper.FINGER_MASS
        finger.inertia = [2.375e-6, 2.375e-6, 7.5e-7]
        joint = finger.add_joint()
        joint.name = f"{side}_finger_joint"
        joint.type = mujoco.mjtJoint.mjJNT_SLIDE
        joint.axis = [0, 1, 0]
        joint.range = [0, gripper.FINGER_STROKE]
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.armature = params.finger_armature
        joint.damping = [params.finger_damping, 0.0, 0.0]   # mujoco 4: polynomial damping coefficients
        for box in local:
            kind = box.name.split("_", 1)[1]
            _add_box(finger, box, f"{side}_{kind}", params, offset=(0, 0, gripper.FINGER_JOINT_Z), rgba=(0.25, 0.25, 0.25, 1))

    weld = spec.add_equality()
    weld.name = "hand_weld"
    weld.type = mujoco.mjtEq.mjEQ_WELD
    weld.objtype = mujoco.mjtObj.mjOBJ_BODY
    weld.name1, weld.name2 = "hand_target", "hand"
    data = np.zeros(len(weld.data))
    data[: len(WELD_DATA)] = WELD_DATA
    weld.data = data
    weld.solref = [0.004, 1.0]   # stiff: the hand lags the target by millimetres, not centimetres
    weld.solimp = [0.95, 0.99, 0.001, 0.5, 2.0]

    couple = spec.add_equality()
    couple.name = "finger_coupling"
    couple.type = mujoco.mjtEq.mjEQ_JOINT
    couple.objtype = mujoco.mjtObj.mjOBJ_JOINT
    couple.name1, couple.name2 = "left_finger_joint", "right_finger_joint"
    data = np.zeros(len(couple.data))
    data[1] = 1.0   # q_left = q_right
    couple.data = data
    couple.solref = [0.004, 1.0]
    couple.solimp = [0.95, 0.99, 0.001, 0.5, 2.0]

    width = spec.add_tendon()
    width.name = "width"
    for side in ("left", "right"):
        width.wrap_joint(f"{side}_finger_joint", 1.0)   # tendon length = opening between the pads

    servo = spec.add_actuator()
    servo.name = "grip"
    servo.trntype = mujoco.mjtTrn.mjTRN_TENDON
    servo.target = "width"
    servo.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    servo.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    gain = np.zeros(len(servo.gainprm))
    gain[0] = params.servo_kp
    servo.gainprm = gain
    bias = np.zeros(len(servo.biasprm))
    bias[1], bias[2] = -params.servo_kp, -params.servo_kv
    servo.biasprm = bias
    servo.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    servo.ctrlrange = [0.0, gripper.MAX_WIDTH]
    servo.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    servo.forcerange = [-params.grip_force, params.grip_force]


def _add_object(spec: mujoco.MjSpec, obj: ObjectModel, hulls: list[trimesh.Trimesh], params: TrialParams) -> None:
    body = spec.worldbody.add_body()
    body.name = "object"
    body.add_freejoint().name = "object_free"
    volumes = np.array([max(h.volume, 1e-12) for h in hulls])
    for i, (hull, volume) in enumerate(zip(hulls, volumes)):
        mesh = spec.add_mesh()
        mesh.name = f"object_part_{i}"
        mesh.uservert = np.asarray(hull.vertices, dtype=np.float32).ravel()
        mesh.userface = np.asarray(hull.faces, dtype=np.int32).ravel()
        geom = body.add_geom()
        geom.name = f"object_part_{i}"
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = mesh.name
        geom.mass = float(obj.mass * volume / volumes.sum())   # split the object's mass by hull volume
        geom.contype, geom.conaffinity = OBJECT_BITS["contype"], OBJECT_BITS["conaffinity"]
        geom.priority = 1
        geom.condim = 4
        geom.friction = [obj.friction, params.torsional_friction, params.rolling_friction]
        geom.solref = params.contact_solref
        geom.solimp = params.contact_solimp
        geom.rgba = [0.3, 0.6, 0.9, 1]


def build_spec(obj: ObjectModel, params: TrialParams, hulls: list[trimesh.Trimesh] | None = None) -> mujoco.MjSpec:
    if not isinstance(obj, ObjectModel):
        raise InvalidInputError(f"expected an ObjectModel, got {type(obj).__name__}", hint="load one with objects.library.load_object")
    hulls = object_hulls(obj) if hulls is None else hulls
    if not hulls:
        raise InvalidInputError(f"object {obj.name!r} has no collision parts", hint="check its convex decomposition")
    spec = mujoco.MjSpec()
    spec.modelname = "ovgrasp_trial"
    spec.option.timestep = params.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0        # stiffer friction relative to normal: less creep in a held grasp
    spec.option.gravity = [0, 0, 0]    # the trial sets gravity (protocol 1: on after the fingers close)
    _add_hand(spec, params)
    _add_object(spec, obj, hulls, params)
    if params.protocol >= 2:
        _add_table(spec, params)
    return spec


def _add_table(spec: mujoco.MjSpec, params: TrialParams) -> None:
    # a mocap body, not a world geom: MuJoCo bounds the world body's geoms at compile time, so
    # a world geom moved per trial would be missed by the broad phase
    body = spec.worldbody.add_body()
    body.name = "table"
    body.mocap = True                           # its frame is the table top's centre (set per trial)
    geom = body.add_geom()
    geom.name = "table"
    geom.type = mujoco.mjtGeom.mjGEOM_BOX
    geom.size = TABLE_HALF
    geom.pos = [0.0, 0.0, -TABLE_HALF[2]]
    geom.contype, geom.conaffinity = TABLE_BITS["contype"], TABLE_BITS["conaffinity"]
    geom.condim = 4
    geom.solref = params.contact_solref
    geom.solimp = params.contact_solimp
    geom.rgba = [0.55, 0.45, 0.35, 1]


def _quat_mat(quat) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, np.float64))
    return mat.reshape(3, 3)


class PartLabeller:
    """Part name of the object surface nearest to a point (object frame).

    Looks up the nearest of many area-uniform surface samples: accurate to about the sample
    spacing (~1 mm on a hand-sized object) and needs no mesh proximity index.
    """

    def __init__(self, obj: ObjectModel, samples: int = 20000):
        points, _, part_ids = obj.sample_surface(samples, seed=0)
        self.tree = cKDTree(points)
        self.part_ids = part_ids
        self.part_names = obj.part_names

    def __call__(self, points: np.ndarray) -> list[str]:
        _, idx = self.tree.query(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        return [self.part_names[int(self.part_ids[i])] for i in np.atleast_1d(idx)]


@dataclass
class TrialScene:
    """A compiled scene plus the ids the trial needs; one per object and worker process."""

    obj: ObjectModel
    params: TrialParams
    model: mujoco.MjModel
    data: mujoco.MjData

    def __post_init__(self):
        self.label_parts = PartLabeller(self.obj)
        m = self.model

        def body(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)

        def joint(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)

        self.hand_body, self.object_body = body("hand"), body("object")
        self.finger_bodies = (body("left_finger"), body("right_finger"))
        self.mocap_id = m.body_mocapid[body("hand_target")]
        self.hand_qpos = m.jnt_qposadr[joint("hand_free")]
        self.object_qpos = m.jnt_qposadr[joint("object_free")]
        self.finger_qpos = np.array([m.jnt_qposadr[joint("left_finger_joint")], m.jnt_qposadr[joint("right_finger_joint")]])
        self.object_geoms = frozenset(np.flatnonzero(m.geom_bodyid == self.object_body).tolist())
        hand_bodies = {self.hand_body, *self.finger_bodies}
        self.hand_geoms = frozenset(i for i in range(m.ngeom) if m.geom_bodyid[i] in hand_bodies)
        self.hand_mask = np.zeros(m.ngeom, bool)
        self.hand_mask[sorted(self.hand_geoms)] = True
        self.geom_side = {i: ("left", "right")[self.finger_bodies.index(m.geom_bodyid[i])]
                          for i in self.hand_geoms if m.geom_bodyid[i] in self.finger_bodies}
        self.table_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table")   # -1 in protocol 1
        self.table_mocap = m.body_mocapid[body("table")] if self.table_geom >= 0 else -1
        # the object's collision vertices (object frame): where its lowest point is for the table
        self.object_vertices = np.concatenate([
            m.mesh_vert[m.mesh_vertadr[m.geom_dataid[g]]: m.mesh_vertadr[m.geom_dataid[g]] + m.mesh_vertnum[m.geom_dataid[g]]]
            @ _quat_mat(m.geom_quat[g]).T + m.geom_pos[g]
            for g in sorted(self.object_geoms)])

    @classmethod
    def build(cls, obj: ObjectModel, params: TrialParams = TrialParams(), hulls=None) -> "TrialScene":
        model = build_spec(obj, params, hulls).compile()
        return cls(obj, params, model, mujoco.MjData(model))

    def geom_name(self, geom: int) -> str:
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom{geom}"
