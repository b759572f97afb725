"""The normalised object-centred frame that the generator works in, and the pose it diffuses.

World -> normalised: ``x_n = Q^T (x_w - centre) / scale``.

- ``centre``: the centroid of the observed cloud.
- ``scale``: a fixed length (``scale_m``, 0.1 m by default), not the cloud radius, so absolute
  size stays visible to the network: the Panda hand opens 8 cm whatever the object, and a
  5 cm mug and a 30 cm box need different grasps.
- ``Q``: with ``canonical_yaw`` (off by default), a rotation about the world vertical (z stays
  up: gravity matters for grasps) that turns the cloud's principal horizontal axis onto +x,
  its sign chosen so that the third moment along it is positive; ``Q = I`` otherwise. Meant
  to spare the network reading an object's yaw off the cloud. In the toy check of
  docs/generation.md it did not help: PCA axes of sampled box clouds are off by 3 degrees
  (median) to 15 (90th percentile), and that spread alone stopped the yaw from being learned,
  while the same clouds at exact multiples of 90 degrees were learned. For clouds with no
  dominant horizontal axis Q is arbitrary but deterministic (exactly isotropic: Q = I).

The diffused pose ``G = (t, R)``: ``R`` is the hand orientation (z = approach, y = finger
motion; ``gripper.py``) in the frame's axes, ``R_n = Q^T R_w``, and ``t`` is the **TCP**
position (hand origin + TCP_Z along z) in the normalised frame. The TCP sits between the
fingertips, on or near the object, so ``t`` lives where the cloud lives; the flange lies
10 cm behind it.

Grasps and points always pass through the same ``NormalisedFrame``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from ovgrasp_studio.gripper import TCP_Z
from ovgrasp_studio.lie.se3_torch import from_rt

_EPS = 1e-12   # third moments this small count as zero (symmetric clouds): the axis then points to +x


def canonical_yaw_rotation(cloud_world: np.ndarray) -> np.ndarray:
    """(3, 3) rotation about z whose x axis is the cloud's principal horizontal direction."""
    xy = np.asarray(cloud_world, np.float64)[:, :2]
    xy = xy - xy.mean(0)
    vals, vecs = np.linalg.eigh(xy.T @ xy / max(len(xy), 1))
    if vals[1] - vals[0] <= _EPS * max(vals[1], _EPS):   # exactly isotropic: no axis to pick
        return np.eye(3)
    axis = vecs[:, 1]                                   # largest eigenvalue
    third = np.mean((xy @ axis) ** 3)
    if third < -_EPS or (abs(third) <= _EPS and (axis[0] < 0 or (axis[0] == 0 and axis[1] < 0))):
        axis = -axis
    c, s = axis
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class NormalisedFrame:
    centre: np.ndarray                 # (3,) world position of the frame origin, metres
    scale: float                       # metres per normalised unit
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))   # Q: frame axes in world coordinates

    @classmethod
    def from_cloud(cls, cloud_world: np.ndarray, scale_m: float, canonical_yaw: bool = False) -> "NormalisedFrame":
        cloud = np.asarray(cloud_world, np.float64)
        rotation = canonical_yaw_rotation(cloud) if canonical_yaw else np.eye(3)
        return cls(centre=cloud.mean(0), scale=float(scale_m), rotation=rotation)

    def points_to_normalised(self, points_world):
        """(..., 3) world points -> normalised; numpy or torch in, same out."""
        return (points_world - _like(self.centre, points_world)) @ _like(self.rotation, points_world) / self.scale

    def points_to_world(self, points_norm):
        return (points_norm * self.scale) @ _like(self.rotation, points_norm).T + _like(self.centre, points_norm)

    def poses_to_normalised(self, poses_world: torch.Tensor) -> torch.Tensor:
        """(..., 4, 4) world hand poses -> (..., 4, 4) normalised TCP poses."""
        rot = poses_world[..., :3, :3]
        tcp = poses_world[..., :3, 3] + TCP_Z * rot[..., :, 2]
        return from_rt(_like(self.rotation, rot).T @ rot, self.points_to_normalised(tcp))

    def poses_to_world(self, poses_norm: torch.Tensor) -> torch.Tensor:
        """Inverse of ``poses_to_normalised``: back to world hand-origin poses."""
        rot = _like(self.rotation, poses_norm) @ poses_norm[..., :3, :3]
        tcp = self.points_to_world(poses_norm[..., :3, 3])
        return from_rt(rot, tcp - TCP_Z * rot[..., :, 2])


def _like(array: np.ndarray, ref):
    if isinstance(ref, torch.Tensor):
        return torch.as_tensor(array, dtype=ref.dtype, device=ref.device)
    return np.asarray(array, dtype=np.asarray(ref).dtype)
