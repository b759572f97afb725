"""The geometry both antipodal samplers share: friction-cone axes, and hand poses on a contact pair.

The mesh sampler of the training data (datagen/antipodal.py) and the cloud sampler of the
baseline generator (generation/antipodal_cloud.py) differ in where their contacts come from
(a ray through a watertight mesh, a ray through an observed cloud); the pose put on a pair and
the table retreat are the same, so they live here, below both in the layer order
(docs/architecture.md). Random draws stay with each sampler: these functions are deterministic.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from ovgrasp_studio import gripper
from ovgrasp_studio.errors import InvalidInputError

PAD_HALF_LENGTH = 0.5 * (gripper.PAD_Z_MAX - gripper.PAD_Z_MIN)   # 8.8 mm along the approach


class ContactSettings:
    """What both samplers' configs share: fields ``mu``, ``width_margin``, ``min_width``,
    ``depth_range``, ``max_retract`` (each config declares them with its own defaults), their
    checks, and what follows from them."""

    def check_contact_settings(self) -> None:
        if not (0 < self.mu < 10):
            raise InvalidInputError(f"friction coefficient mu must be in (0, 10), got {self.mu}")
        if not (0 <= self.width_margin < gripper.MAX_WIDTH
                and 0 < self.min_width < gripper.MAX_WIDTH - self.width_margin):
            raise InvalidInputError("width_margin/min_width leave no admissible grasp width",
                                    hint=f"keep min_width < {gripper.MAX_WIDTH} - width_margin")
        lo, hi = self.depth_range
        if not (lo <= hi and max(abs(lo), abs(hi)) < PAD_HALF_LENGTH and 0 <= self.max_retract < PAD_HALF_LENGTH):
            raise InvalidInputError(f"depth offsets must stay within the pad (|d| < {PAD_HALF_LENGTH:.4f} m)",
                                    hint="so the contact still lies on the fingertip pad")

    @property
    def cone_half_angle(self) -> float:
        return math.atan(self.mu)

    @property
    def max_contact_width(self) -> float:
        return gripper.MAX_WIDTH - self.width_margin

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def perpendicular_basis(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (N, 3) each, orthogonal to each axis and to each other (u x v = axis)."""
    helper = np.eye(3)[np.argmin(np.abs(axes), axis=1)]   # the coordinate axis least aligned
    u = np.cross(axes, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axes, u)
    return u, v


def sample_in_cone(axes: np.ndarray, half_angle: float, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) unit vectors uniform over the solid angle of the cone of ``half_angle`` about each axis."""
    axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    n = len(axes)
    cos_t = rng.uniform(math.cos(half_angle), 1.0, n)
    sin_t = np.sqrt(np.clip(1.0 - cos_t**2, 0.0, None))
    phi = rng.uniform(0.0, 2 * math.pi, n)
    u, v = perpendicular_basis(axes)
    return cos_t[:, None] * axes + sin_t[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)


def hand_poses_on_pairs(p1: np.ndarray, p2: np.ndarray, theta: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """(P, 4, 4) float64 hand poses whose pads close along p1 -> p2 (the hand's +y), approaching
    along z = cos(theta) u + sin(theta) v (perpendicular_basis(y)), the TCP at the contacts'
    midpoint moved ``depth`` along z (d > 0 reaches in, d < 0 pulls back)."""
    y = (p2 - p1) / np.linalg.norm(p2 - p1, axis=1, keepdims=True)
    u, v = perpendicular_basis(y)
    z = np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * v
    x = np.cross(y, z)
    tcp = 0.5 * (p1 + p2) + depth[:, None] * z
    poses = np.tile(np.eye(4), (len(y), 1, 1))
    poses[:, :3, 0], poses[:, :3, 1], poses[:, :3, 2] = x, y, z
    poses[:, :3, 3] = tcp - gripper.TCP_Z * z
    return poses


def retract_to_clear_table(poses: np.ndarray, depth: np.ndarray, *, table_z: float = 0.0, clearance: float,
                           max_retract: float) -> tuple[np.ndarray, np.ndarray]:
    """Pull each hand back along its approach until its open hand clears the table top at
    ``table_z`` by ``clearance``, if that keeps the TCP offset at ``depth`` + shift >= -max_retract
    (the contact still on the pad); returns the moved poses and a (K,) bool of those that clear it."""
    poses = poses.copy()
    lowest = gripper.lowest_z(poses, gripper.MAX_WIDTH)          # the trial starts fully open
    approach_z = poses[:, 2, 2]
    short = (table_z + clearance) - lowest                       # > 0: how far the hand must rise
    need = short > 0
    # moving the hand by s along its approach raises its lowest point by -s * approach_z
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where(need & (approach_z < -1e-6), short / approach_z, 0.0)   # negative: a pull-back
    new_depth = depth + shift
    fixable = need & (approach_z < -1e-6) & (new_depth >= -max_retract)
    poses[fixable, :3, 3] += shift[fixable, None] * poses[fixable, :3, 2]
    return poses, (~need) | fixable
