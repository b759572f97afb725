"""The normalised object-centred frame that the generator works in, and the pose it diffuses.

World -> normalised: ``x_n = (x_w - centre) / scale`` where ``centre`` is the centroid of the
observed cloud and ``scale`` a fixed length (``scale_m``, 0.1 m by default). A fixed scale,
not the cloud radius, keeps absolute size visible to the network: the Panda hand opens
8 cm whatever the object, so a 5 cm mug and a 30 cm box need different grasps. Axes are the
world's (no rotation), so the frame is a pure translation + isotropic scaling.

The diffused pose ``G = (t, R)``: ``R`` is the hand orientation (world axes, z = approach,
y = finger motion; see ``gripper.py``) and ``t`` is the **TCP** position (hand origin +
TCP_Z along z) in the normalised frame. The TCP sits between the fingertips, on or near
the object, so ``t`` lives where the cloud lives; the flange lies 10 cm behind it.

Grasps and points always pass through the same ``NormalisedFrame``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ovgrasp_studio.gripper import TCP_Z
from ovgrasp_studio.lie.se3_torch import from_rt


@dataclass(frozen=True)
class NormalisedFrame:
    centre: np.ndarray   # (3,) world position of the frame origin, metres
    scale: float         # metres per normalised unit

    @classmethod
    def from_cloud(cls, cloud_world: np.ndarray, scale_m: float) -> "NormalisedFrame":
        return cls(centre=np.asarray(cloud_world, np.float64).mean(0), scale=float(scale_m))

    def points_to_normalised(self, points_world):
        """(..., 3) world points -> normalised; numpy or torch in, same out."""
        return (points_world - _like(self.centre, points_world)) / self.scale

    def points_to_world(self, points_norm):
        return points_norm * self.scale + _like(self.centre, points_norm)

    def poses_to_normalised(self, poses_world: torch.Tensor) -> torch.Tensor:
        """(..., 4, 4) world hand poses -> (..., 4, 4) normalised TCP poses (rotation untouched)."""
        rot = poses_world[..., :3, :3]
        tcp = poses_world[..., :3, 3] + TCP_Z * rot[..., :, 2]
        return from_rt(rot, self.points_to_normalised(tcp))

    def poses_to_world(self, poses_norm: torch.Tensor) -> torch.Tensor:
        """Inverse of ``poses_to_normalised``: back to world hand-origin poses."""
        rot = poses_norm[..., :3, :3]
        tcp = self.points_to_world(poses_norm[..., :3, 3])
        return from_rt(rot, tcp - TCP_Z * rot[..., :, 2])


def _like(array: np.ndarray, ref):
    if isinstance(ref, torch.Tensor):
        return torch.as_tensor(array, dtype=ref.dtype, device=ref.device)
    return np.asarray(array, dtype=np.asarray(ref).dtype)
