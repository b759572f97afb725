"""A simple Panda-hand wireframe for drawing many grasps at once (hand frame of gripper.py).

Each grasp is two line strips: the fingers as a "U" (tip → knuckle → other knuckle → tip)
at full opening, and a stem from the knuckles back to the flange, so the approach
direction (+z) reads at a glance. All K grasps go into one LineStrips3D batch.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio import gripper

_Q = gripper.MAX_WIDTH / 2
U_STRIP = np.array([[0.0, _Q, gripper.PAD_Z_MAX], [0.0, _Q, gripper.FINGER_JOINT_Z],
                    [0.0, -_Q, gripper.FINGER_JOINT_Z], [0.0, -_Q, gripper.PAD_Z_MAX]])
STEM_STRIP = np.array([[0.0, 0.0, gripper.FINGER_JOINT_Z], [0.0, 0.0, 0.0]])
STRIPS_PER_GRASP = 2


def grasp_strips(poses: np.ndarray) -> list[np.ndarray]:
    """(K, 4, 4) world hand poses → 2K strips (float32), grasp k's at indices 2k and 2k + 1."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
    rot, trans = poses[:, :3, :3], poses[:, None, :3, 3]
    u = np.einsum("kij,mj->kmi", rot, U_STRIP) + trans
    stem = np.einsum("kij,mj->kmi", rot, STEM_STRIP) + trans
    strips: list[np.ndarray] = []
    for a, b in zip(u.astype(np.float32), stem.astype(np.float32)):
        strips += [a, b]
    return strips


def per_strip(values: np.ndarray) -> np.ndarray:
    """Repeat a per-grasp array (colours, radii, labels) for the grasp's strips."""
    return np.repeat(np.asarray(values), STRIPS_PER_GRASP, axis=0)
