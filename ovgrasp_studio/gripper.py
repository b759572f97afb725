"""The Franka Panda hand: the one place its geometry and frame convention live.

Hand frame (the frame a grasp pose places in the world):
    origin  the hand's mounting flange (Menagerie ``hand`` body origin)
    +z      approach direction: the fingers point along +z
    ±y      finger motion: the left finger opens towards +y, the right towards -y
    +x      completes a right-handed frame (the palm's short side)

A grasp pose ``g`` is a 4x4 float32 matrix whose columns are the hand axes and origin in
world coordinates, so ``p_world = g[:3, :3] @ p_hand + g[:3, 3]``.

Dimensions follow MuJoCo Menagerie ``franka_emika_panda/hand.xml`` (Apache-2.0): finger
joints at z = 0.0584, stroke 0-0.04 m per finger, TCP at z = 0.1034. The box extents
below were measured from the Franka collision meshes shipped in ``pybullet_data``
(``franka_panda/meshes/collision/{hand,finger}.obj``, Apache-2.0) and rounded outwards,
so a box approximation never misses a real collision.

``width`` everywhere is the opening between the two inner pad faces (0 closed,
MAX_WIDTH fully open); each finger sits at ``width / 2`` from the hand's y = 0 plane.
Every function takes K poses at once and returns arrays with a leading K axis; the
geometry functions also accept torch tensors (same device and dtype in, out).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ovgrasp_studio.errors import InvalidInputError

FINGER_JOINT_Z = 0.0584        # finger slide joints, hand frame
FINGER_STROKE = 0.04           # travel of one finger, metres
MAX_WIDTH = 2 * FINGER_STROKE  # full opening between the pads
TCP_Z = 0.1034                 # tool centre point: middle of the fingertip pads

# Fingertip pad: the inner, flat part of a finger that touches the object. Finger-local
# z 0.0362-0.0538 is where the Franka finger mesh's inner face is flat (y = 0).
PAD_HALF_X = 0.0088
PAD_Z_MIN = FINGER_JOINT_Z + 0.0362   # 0.0946
PAD_Z_MAX = FINGER_JOINT_Z + 0.0538   # 0.1122
PAD_THICKNESS = 0.0144                # pad depth along y, from the inner face outwards

# Finger body below the pad (knuckle), set back from the inner face by 2.6 mm.
BODY_HALF_X = 0.0105
BODY_Y_MIN, BODY_Y_MAX = 0.0026, 0.0264
BODY_Z_MIN, BODY_Z_MAX = FINGER_JOINT_Z, PAD_Z_MIN

# Palm, in two slabs: the wide base and the narrower top where the fingers ride.
PALM_HALF_Y = 0.1022
PALM_BASE_Z = (-0.026, 0.020)
PALM_BASE_HALF_X = 0.0316
PALM_TOP_Z = (0.020, 0.066)
PALM_TOP_HALF_X = 0.021

HAND_MASS = 0.73               # kg, Menagerie
FINGER_MASS = 0.015


@dataclass(frozen=True)
class HandBox:
    """One collision box of the hand, in the hand frame."""

    name: str
    center: np.ndarray        # (3,)
    half_extents: np.ndarray  # (3,)
    finger: str | None        # "left" | "right" for finger boxes, None for the palm


def _box(name: str, lo, hi, finger=None) -> HandBox:
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    return HandBox(name, (lo + hi) / 2, (hi - lo) / 2, finger)


def _check_width(width: float) -> float:
    width = float(width)
    if not (0.0 <= width <= MAX_WIDTH + 1e-9):
        raise InvalidInputError(
            f"gripper width {width} m is outside the Panda hand's range",
            hint=f"use a width between 0 and {MAX_WIDTH} m (the opening between the fingertip pads)",
        )
    return min(width, MAX_WIDTH)


def finger_boxes(width: float = MAX_WIDTH) -> list[HandBox]:
    """The four finger boxes (pad and body of each finger) at an opening ``width``."""
    q = _check_width(width) / 2
    boxes = []
    for side, s in (("left", 1.0), ("right", -1.0)):
        pad_y = sorted((s * q, s * (q + PAD_THICKNESS)))
        body_y = sorted((s * (q + BODY_Y_MIN), s * (q + BODY_Y_MAX)))
        boxes.append(_box(f"{side}_pad", (-PAD_HALF_X, pad_y[0], PAD_Z_MIN), (PAD_HALF_X, pad_y[1], PAD_Z_MAX), side))
        boxes.append(_box(f"{side}_body", (-BODY_HALF_X, body_y[0], BODY_Z_MIN), (BODY_HALF_X, body_y[1], BODY_Z_MAX), side))
    return boxes


def palm_boxes() -> list[HandBox]:
    return [
        _box("palm_base", (-PALM_BASE_HALF_X, -PALM_HALF_Y, PALM_BASE_Z[0]), (PALM_BASE_HALF_X, PALM_HALF_Y, PALM_BASE_Z[1])),
        _box("palm_top", (-PALM_TOP_HALF_X, -PALM_HALF_Y, PALM_TOP_Z[0]), (PALM_TOP_HALF_X, PALM_HALF_Y, PALM_TOP_Z[1])),
    ]


def hand_boxes(width: float = MAX_WIDTH) -> list[HandBox]:
    """All collision boxes of the hand (palm and both fingers) at an opening ``width``."""
    return palm_boxes() + finger_boxes(width)


def closing_region(width: float = MAX_WIDTH) -> HandBox:
    """The box swept by the pads as they close: points inside it end up between the fingers."""
    q = _check_width(width) / 2
    return _box("closing_region", (-PAD_HALF_X, -q, PAD_Z_MIN), (PAD_HALF_X, q, PAD_Z_MAX))


# ---------------------------------------------------------------- vectorised queries

def _backend(x):
    """numpy, or torch when given a tensor (torch is imported only then)."""
    if type(x).__module__.startswith("torch"):
        import torch

        return torch
    return np


def _as_poses(poses, xp):
    if xp is np:
        poses = np.asarray(poses)
        if not np.issubdtype(poses.dtype, np.floating):
            poses = poses.astype(np.float32)
    if poses.ndim == 2:
        poses = poses[None]
    if poses.ndim != 3 or tuple(poses.shape[1:]) != (4, 4):
        raise InvalidInputError(
            f"grasp poses must have shape (K, 4, 4), got {tuple(poses.shape)}",
            hint="stack K homogeneous 4x4 hand poses (world frame) into one array",
        )
    if not bool(xp.isfinite(poses).all()):
        raise InvalidInputError("grasp poses contain NaN or inf", hint="drop or fix the non-finite poses first")
    return poses


def _as_points(points, xp, like):
    if xp is np:
        points = np.asarray(points, dtype=like.dtype)
    else:
        points = xp.as_tensor(points, dtype=like.dtype, device=like.device)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InvalidInputError(
            f"points must have shape (N, 3), got {tuple(points.shape)}", hint="pass an (N, 3) point cloud in metres"
        )
    if not bool(xp.isfinite(points).all()):
        raise InvalidInputError("points contain NaN or inf", hint="remove non-finite points from the cloud")
    return points


def _const(values, like, xp):
    if xp is np:
        return np.asarray(values, dtype=like.dtype)
    return xp.as_tensor(np.asarray(values), dtype=like.dtype, device=like.device)


def pad_points_local(width: float = MAX_WIDTH, points_per_finger: int = 16) -> np.ndarray:
    """(2 * points_per_finger, 3) grid on both inner pad faces, hand frame; left finger first."""
    n = int(points_per_finger)
    side = int(round(np.sqrt(n)))
    if n < 1 or side * side != n:
        raise InvalidInputError(
            f"points_per_finger must be a perfect square (a side x side grid on the pad), got {points_per_finger}",
            hint="use 1, 4, 9, 16 or 25",
        )
    q = _check_width(width) / 2
    if side == 1:
        xs, zs = np.zeros(1), np.array([TCP_Z])
    else:
        xs = np.linspace(-PAD_HALF_X, PAD_HALF_X, side)
        zs = np.linspace(PAD_Z_MIN, PAD_Z_MAX, side)
    gx, gz = np.meshgrid(xs, zs, indexing="ij")
    grid = np.stack([gx.ravel(), np.zeros(n), gz.ravel()], axis=1)
    left, right = grid.copy(), grid.copy()
    left[:, 1], right[:, 1] = q, -q
    return np.concatenate([left, right], axis=0)


def finger_surface_points(poses, width: float = MAX_WIDTH, points_per_finger: int = 16):
    """F(g) of the paper's Eq. (5): the inner pad surface points of each grasp, world frame.

    poses (K, 4, 4) -> (K, 2 * points_per_finger, 3), left finger's points first.
    """
    xp = _backend(poses)
    poses = _as_poses(poses, xp)
    local = _const(pad_points_local(width, points_per_finger), poses, xp)
    return xp.einsum("kij,mj->kmi", poses[:, :3, :3], local) + poses[:, None, :3, 3]


def to_hand_frame(poses, points):
    """Points (N, 3) expressed in each hand frame: (K, N, 3), p_hand = R^T (p - t)."""
    xp = _backend(poses)
    poses = _as_poses(poses, xp)
    points = _as_points(points, xp, poses)
    rel = points[None, :, :] - poses[:, None, :3, 3]
    return xp.einsum("kji,knj->kni", poses[:, :3, :3], rel)


def _inside_boxes(local, boxes: list[HandBox], margin: float, xp):
    """(K, N) bool: local points inside any of the boxes grown by margin."""
    inside = None
    for box in boxes:
        c = _const(box.center, local, xp)
        h = _const(box.half_extents + margin, local, xp)
        hit = (xp.abs(local - c) <= h).all(-1)
        inside = hit if inside is None else (inside | hit)
    return inside


def _chunked(poses, points, fn, chunk_points: int = 4_000_000):
    """Apply fn(local (k, N, 3)) over chunks of poses, bounding memory at ~chunk_points."""
    xp = _backend(poses)
    poses = _as_poses(poses, xp)
    n = max(1, len(points))
    step = max(1, chunk_points // n)
    parts = [fn(to_hand_frame(poses[i : i + step], points)) for i in range(0, len(poses), step)]
    if not parts:
        return fn(to_hand_frame(poses, points))
    return parts[0] if len(parts) == 1 else xp.cat(parts) if xp is not np else np.concatenate(parts)


def points_in_hand_mask(poses, points, width: float = MAX_WIDTH, margin: float = 0.0):
    """(K, N) bool: which cloud points lie inside the hand (palm or fingers) at each pose."""
    xp = _backend(poses)
    boxes = hand_boxes(width)
    return _chunked(poses, points, lambda local: _inside_boxes(local, boxes, margin, xp))


def points_in_hand(poses, points, width: float = MAX_WIDTH, margin: float = 0.0):
    """(K,) int: how many cloud points penetrate the hand at each pose (collision-aware filtering)."""
    mask = points_in_hand_mask(poses, points, width, margin)
    return mask.sum(-1)


def _hand_frame_coords(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, K, 3) float32 coordinates of every point in every hand frame, via one matrix product."""
    rot = poses[:, :3, :3].astype(np.float32)                       # (K, 3, 3), columns = hand axes
    rcat = rot.transpose(1, 0, 2).reshape(3, -1)                    # (3, 3K): [R_0 | R_1 | ...]
    local = (points @ rcat).reshape(len(points), len(poses), 3)     # p @ R_k = R_k^T p
    offset = np.einsum("ki,kij->kj", poses[:, :3, 3].astype(np.float32), rot)   # R_k^T t_k
    return local - offset[None]


def count_points_in_hand(poses: np.ndarray, points: np.ndarray, width: float = MAX_WIDTH, margin: float = 0.0,
                         chunk: int = 256) -> np.ndarray:
    """(K,) int64 points_in_hand for numpy arrays, in float32 with one BLAS product per chunk of
    poses instead of a per-pose einsum (about 10x faster; the samplers' collision checks)."""
    poses = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    points = np.asarray(points, np.float32).reshape(-1, 3)
    boxes = [(b.center.astype(np.float32), (b.half_extents + margin).astype(np.float32)) for b in hand_boxes(width)]
    counts = np.zeros(len(poses), np.int64)
    for start in range(0, len(poses), chunk):
        local = _hand_frame_coords(poses[start:start + chunk], points)
        inside = np.zeros(local.shape[:2], bool)
        for center, half in boxes:
            inside |= (np.abs(local - center) <= half).all(-1)
        counts[start:start + chunk] = inside.sum(0)
    return counts


def points_between_fingers(poses, points, width: float = MAX_WIDTH):
    """(K, N) bool: which points lie in the closing region (between the pads) at each pose."""
    xp = _backend(poses)
    region = [closing_region(width)]
    return _chunked(poses, points, lambda local: _inside_boxes(local, region, 0.0, xp))


def closing_region_points(poses, points, width: float = MAX_WIDTH):
    """(K,) int: how many points each grasp would close on (0 means it grasps air)."""
    return points_between_fingers(poses, points, width).sum(-1)


def box_corners(width: float = MAX_WIDTH) -> np.ndarray:
    """(8 * n_boxes, 3) corners of every hand box at ``width``, hand frame."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float64)
    return np.concatenate([b.center + signs * b.half_extents for b in hand_boxes(width)])


def lowest_z(poses, width: float = MAX_WIDTH) -> np.ndarray:
    """(K,) lowest world z of the hand's boxes at ``width`` (boxes are convex: a corner is lowest);
    compared with a table height it says whether the hand reaches through the table."""
    poses = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    z = np.einsum("kj,cj->kc", poses[:, 2, :3], box_corners(width)) + poses[:, 2, 3][:, None]
    return z.min(axis=1)


def tcp_positions(poses):
    """(K, 3) world positions of the tool centre point."""
    xp = _backend(poses)
    poses = _as_poses(poses, xp)
    return poses[:, :3, 2] * TCP_Z + poses[:, :3, 3]


def pose_from_tcp(tcp, approach, closing) -> np.ndarray:
    """A (4, 4) float32 grasp pose from a TCP position, an approach (+z) and a closing (+y) direction.

    ``closing`` is orthogonalised against ``approach``; x = y × z.
    """
    tcp = np.asarray(tcp, np.float64)
    z = np.asarray(approach, np.float64)
    y = np.asarray(closing, np.float64)
    nz = np.linalg.norm(z)
    if tcp.shape != (3,) or z.shape != (3,) or y.shape != (3,) or nz < 1e-9:
        raise InvalidInputError(
            "pose_from_tcp needs a 3-vector TCP, a non-zero approach and a closing direction",
            hint="pass three length-3 vectors in world coordinates",
        )
    z = z / nz
    y = y - z * (y @ z)
    ny = np.linalg.norm(y)
    if ny < 1e-9:
        raise InvalidInputError(
            "the closing direction is parallel to the approach direction", hint="pick a closing direction across the approach"
        )
    y = y / ny
    x = np.cross(y, z)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = x, y, z
    pose[:3, 3] = tcp - TCP_Z * z
    return pose.astype(np.float32)
