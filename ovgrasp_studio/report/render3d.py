"""Top grasps drawn in 3D around the object with MuJoCo's offscreen renderer.

A scene of its own (nothing is simulated): the table top, the object at its observed pose
with the asked-for part tinted (recording.colors.TARGET_PART), and one Panda hand per grasp
built from gripper.hand_boxes at full opening, coloured per rank. World frame as everywhere:
metres, +z up, the table top at z = 0.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.perception import gl

gl.ensure_backend()

import mujoco  # noqa: E402

from ovgrasp_studio import gripper  # noqa: E402
from ovgrasp_studio.errors import OvgraspError  # noqa: E402
from ovgrasp_studio.perception.camera import rotation_to_quat  # noqa: E402
from ovgrasp_studio.report.offscreen import Picture  # noqa: E402
from ovgrasp_studio.recording import colors as C  # noqa: E402

HAND_ALPHA = 0.6          # see-through, so the part inside the fingers shows
MARKER_RADIUS = 0.005    # a contact point's sphere (m): visible at a close-up's scale
CONTACT_COLORS = ((0, 230, 230), (255, 255, 255))    # left, right finger (recording.colors.CONTACTS first)
RANK_COLORS = ((46, 160, 67), (9, 105, 218), (191, 135, 0), (130, 80, 223), (207, 34, 46))


def _rgba(rgb, alpha: float = 1.0) -> list[float]:
    return [c / 255 for c in rgb] + [alpha]


def build_model(obj, object_pose: np.ndarray, poses: np.ndarray, target_part: str | None,
                size: tuple[int, int], *, markers=(), hand_alpha: float = HAND_ALPHA) -> mujoco.MjModel:
    """The picture's scene; ``markers``: (world xyz, rgb) spheres drawn on top (contact points)."""
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = int(size[0]), int(size[1])
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.visual.quality.offsamples = 4
    spec.visual.quality.shadowsize = 0        # no light casts one; a 4096² shadow map cost ~0.3 s per picture
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.97, 0.97, 0.98], rgb2=[0.80, 0.84, 0.90], width=64, height=64)
    world = spec.worldbody
    world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.4, 0.4, 0.01], pos=[0, 0, -0.01],
                   rgba=_rgba((200, 190, 175)))
    pose = np.asarray(object_pose, np.float64)
    body = world.add_body(name="object", pos=pose[:3, 3].tolist(), quat=rotation_to_quat(pose[:3, :3]).tolist())
    for p, name in enumerate(obj.part_names):
        faces = np.flatnonzero(obj.face_part == p)
        if faces.size == 0:
            continue
        sub = obj.mesh.submesh([faces], append=True)
        verts = np.asarray(sub.vertices, np.float64)
        if len(verts) < 4:
            verts = np.vstack([verts, np.repeat(verts[:1], 4 - len(verts), axis=0)])
        mesh = spec.add_mesh(name=f"part{p}")
        mesh.uservert = verts.ravel().tolist()
        mesh.userface = np.asarray(sub.faces, np.int64).ravel().tolist()
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        color = C.TARGET_PART if name == target_part else C.OTHER_PART
        body.add_geom(name="part_target" if name == target_part else f"part{p}", type=mujoco.mjtGeom.mjGEOM_MESH,
                      meshname=mesh.name, rgba=_rgba(color))
    boxes = gripper.hand_boxes(gripper.MAX_WIDTH)
    for i, g in enumerate(np.asarray(poses, np.float64).reshape(-1, 4, 4)):
        hand = world.add_body(name=f"hand{i}", pos=g[:3, 3].tolist(), quat=rotation_to_quat(g[:3, :3]).tolist())
        rgba = _rgba(RANK_COLORS[i % len(RANK_COLORS)], hand_alpha)
        for box in boxes:
            hand.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=box.half_extents.tolist(), pos=box.center.tolist(),
                          rgba=rgba)
    for j, (xyz, rgb) in enumerate(markers):
        world.add_geom(name=f"marker{j}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[MARKER_RADIUS, 0, 0],
                       pos=np.asarray(xyz, np.float64).tolist(), rgba=_rgba(rgb), contype=0, conaffinity=0)
    try:
        return spec.compile()
    except Exception as exc:
        raise OvgraspError(f"MuJoCo could not build the grasp picture: {exc}") from None


def side_views(poses: np.ndarray) -> tuple[tuple[float, float], ...]:
    """Two (azimuth, elevation) camera angles (degrees, MuJoCo's convention) around the best
    grasp's approach: square to it and low, where the fingers and the part between them show,
    then from above and behind the hand."""
    approach = np.asarray(poses, np.float64).reshape(-1, 4, 4)[0, :3, 2]
    base = float(np.degrees(np.arctan2(approach[1], approach[0]))) if np.hypot(*approach[:2]) > 1e-3 else 0.0
    return (base + 90.0, -20.0), (base + 35.0, -55.0)


def render_grasps(obj, object_pose: np.ndarray, poses: np.ndarray, target_part: str | None = None, *,
                  size: tuple[int, int] = (420, 320), angles=None) -> list[np.ndarray]:
    """One RGB image per (azimuth, elevation) in degrees of the object with the given grasps
    (best first). By default two angles: where the asked part shows most (``part_angles``),
    starting from side_views."""
    poses = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    search = angles is None and target_part is not None and target_part in obj.part_names
    angles = angles or (side_views(poses) if len(poses) else ((-60.0, -30.0), (30.0, -30.0)))
    model = build_model(obj, object_pose, poses, target_part, size)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lo, hi = np.asarray(obj.mesh.bounds, np.float64)
    centre = np.asarray(object_pose, np.float64)[:3, :3] @ ((lo + hi) / 2) + np.asarray(object_pose)[:3, 3]
    extent = max(float(np.linalg.norm(hi - lo)), 0.05)
    if len(poses):    # frame the object and the best hand (its origin is ~10 cm behind the TCP)
        centre = 0.7 * centre + 0.3 * poses[0, :3, 3]
        extent = max(extent, float(np.linalg.norm(poses[0, :3, 3] - centre)) * 1.6)
    images = []
    with Picture(model, size[0], size[1]) as picture:
        camera = mujoco.MjvCamera()
        camera.lookat[:] = centre
        camera.distance = 1.7 * extent + 0.1
        if search:
            angles = part_angles(picture, model, data, camera, angles)
        for az, el in angles:
            camera.azimuth, camera.elevation = az, el
            images.append(picture.rgb(data, camera))
    return images


def closeup_angle(pose: np.ndarray) -> tuple[float, float]:
    """(azimuth, elevation) looking at the hand across its finger plane (along its x axis), from
    the side above the TCP, so both fingers and the part between them show side by side."""
    x_axis = np.asarray(pose, np.float64)[:3, 0]
    d = x_axis if x_axis[2] >= 0 else -x_axis            # the camera sits on the upper side
    forward = -d                                        # from the camera towards the TCP
    az = float(np.degrees(np.arctan2(forward[1], forward[0])))
    el = float(np.degrees(np.arcsin(np.clip(forward[2], -1, 1))))
    return az, min(el, -15.0)


def render_closeup(obj, object_pose: np.ndarray, pose: np.ndarray, contacts=(), target_part: str | None = None,
                   *, size: tuple[int, int] = (160, 160), distance: float = 0.17) -> np.ndarray:
    """g* alone, close: the object (asked part orange), the hand see-through and its contact
    points (``contacts``: world xyz per finger, None where it touched nothing) as spheres."""
    pose = np.asarray(pose, np.float64).reshape(4, 4)
    markers = [(c, CONTACT_COLORS[i % 2]) for i, c in enumerate(contacts) if c is not None]
    model = build_model(obj, object_pose, pose[None], target_part, size, markers=markers, hand_alpha=0.35)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    tcp = pose[:3, :3] @ np.array([0.0, 0.0, gripper.TCP_Z]) + pose[:3, 3]
    with Picture(model, size[0], size[1]) as picture:
        camera = mujoco.MjvCamera()
        camera.lookat[:] = tcp
        camera.distance = distance
        camera.azimuth, camera.elevation = closeup_angle(pose)
        return picture.rgb(data, camera)


def part_angles(picture, model, data, camera, start, n: int = 2) -> list[tuple[float, float]]:
    """The ``n`` angles, at least 90 degrees of azimuth apart, from which the asked part (its
    geoms are named part_target) shows the most pixels past the hands, among 8 around ``start``'s
    first azimuth at two heights (a segmentation render each; ``start``'s angles win ties)."""
    target = {i for i in range(model.ngeom) if model.geom(i).name == "part_target"}
    base = start[0][0]
    candidates = list(start) + [(base + da, el) for el in (-20.0, -50.0) for da in (0.0, 90.0, 180.0, 270.0)]
    counts = []
    for az, el in candidates:
        camera.azimuth, camera.elevation = az, el
        counts.append(int(np.isin(picture.geoms(data, camera), list(target)).sum()))
    order = sorted(range(len(candidates)), key=lambda i: -counts[i])            # stable: start first on ties
    chosen = []
    for i in order:
        az = candidates[i][0]
        if all(abs((az - candidates[j][0] + 180) % 360 - 180) >= 90 for j in chosen):
            chosen.append(i)
        if len(chosen) == n:
            break
    return [candidates[i] for i in chosen]
