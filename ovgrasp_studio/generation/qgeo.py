"""Q_geo (the paper's Eq. 7): a grasp-quality discriminator on (grasp pose, local cloud) -> [0, 1].

Input for each candidate, all in that grasp's own frame (TCP origin, hand axes), so the
network never has to learn rigid invariance:
- the local cloud: ``num_local_points`` points drawn uniformly from those within
  ``crop_radius_m`` of the TCP, divided by the radius (coordinates in [-1, 1]); fewer
  in-radius points are repeated, none at all gives zeros and an occupancy of 0;
- pose features: gravity in the grasp frame (a grasp from below the table is different
  from one from above), the cloud centroid relative to the TCP (scaled by ``scale_m``),
  and the in-radius occupancy ``count / N`` (unchanged by uniform subsampling of the cloud).
A PointNet (shared MLP + max-pool) encodes the points; an MLP maps [point feature, pose
features] to one logit. ``sigmoid(logit)`` is the score; training uses BCE on logits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation.clouds import validate_cloud
from ovgrasp_studio.gripper import TCP_Z

GRAVITY_DIR = (0.0, 0.0, -1.0)   # world -z
POSE_FEATURES = 7


@dataclass(frozen=True)
class QGeoConfig:
    crop_radius_m: float = 0.08
    num_local_points: int = 256
    point_mlp: tuple[int, ...] = (64, 128, 256)
    head_mlp: tuple[int, ...] = (256, 128)
    scale_m: float = 0.1            # length unit of the centroid offset feature


def _mlp(channels: list[int], final_activation: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (c_in, c_out) in enumerate(zip(channels[:-1], channels[1:])):
        layers.append(nn.Linear(c_in, c_out))
        if final_activation or i < len(channels) - 2:
            layers += [nn.LayerNorm(c_out), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


class QGeo(nn.Module):
    """(B, M, 3) local points in the grasp frame + (B, 7) pose features -> (B,) logits."""

    def __init__(self, config: QGeoConfig = QGeoConfig()):
        super().__init__()
        self.config = config
        self.point_mlp = _mlp([3, *config.point_mlp], final_activation=True)
        self.head = _mlp([config.point_mlp[-1] + POSE_FEATURES, *config.head_mlp, 1], final_activation=False)

    def forward(self, local_points: torch.Tensor, pose_features: torch.Tensor) -> torch.Tensor:
        pooled = self.point_mlp(local_points).amax(dim=1)
        return self.head(torch.cat([pooled, pose_features], -1)).squeeze(-1)


def qgeo_inputs(poses: torch.Tensor, cloud: torch.Tensor, config: QGeoConfig,
                generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """World poses (K, 4, 4) and one world cloud (N, 3) -> local points (K, M, 3), pose features (K, 7)."""
    rot = poses[:, :3, :3]
    tcp = poses[:, :3, 3] + TCP_Z * rot[:, :, 2]
    local = torch.einsum("kji,knj->kni", rot, cloud[None] - tcp[:, None])   # R^T (p - tcp)
    dist = local.norm(dim=-1)                                                # (K, N)
    inside = dist <= config.crop_radius_m
    count = inside.sum(-1)                                                   # (K,)
    m = config.num_local_points
    # Random keys in [0, 1) for in-radius points and 2 elsewhere: the m smallest are a uniform
    # subset of the in-radius points (all of them first when fewer than m).
    keys = torch.rand(dist.shape, generator=generator, dtype=dist.dtype, device=dist.device)
    keys = torch.where(inside, keys, torch.full_like(keys, 2.0))
    order = keys.topk(min(m, keys.shape[1]), dim=-1, largest=False).indices
    # Slots past the in-radius count repeat the in-radius points cyclically (every slot index
    # stays below min(m, N), since count <= N).
    slot = torch.arange(m, device=dist.device)[None].expand(len(poses), m)
    slot = torch.where(slot < count[:, None], slot, slot % count.clamp_min(1)[:, None])
    picked = torch.gather(order, 1, slot)
    points = torch.gather(local, 1, picked[..., None].expand(-1, -1, 3)) / config.crop_radius_m
    points = torch.where((count > 0)[:, None, None], points, torch.zeros_like(points))

    gravity = torch.as_tensor(GRAVITY_DIR, dtype=poses.dtype, device=poses.device)
    centroid = cloud.mean(0)
    feats = torch.cat([
        torch.einsum("kji,j->ki", rot, gravity),
        torch.einsum("kji,kj->ki", rot, centroid[None] - tcp) / config.scale_m,
        (count.to(poses.dtype) / cloud.shape[0])[:, None],
    ], -1)
    return points, feats


def qgeo_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy on logits (numerically stable); labels 1 = the grasp held in MuJoCo."""
    return F.binary_cross_entropy_with_logits(logits, labels.to(logits.dtype))


@torch.inference_mode()
def score_grasps(model: QGeo, cloud, poses, *, seed: int = 0, batch_size: int = 512) -> np.ndarray:
    """Score_geo of K world grasp poses (K, 4, 4) on a world cloud (N, 3): (K,) float32 in [0, 1]."""
    cloud_np = validate_cloud(cloud)
    poses_np = np.asarray(poses, dtype=np.float32)
    if poses_np.ndim != 3 or poses_np.shape[1:] != (4, 4) or not np.isfinite(poses_np).all():
        raise InvalidInputError(f"grasp poses must be a finite (K, 4, 4) array, got shape {poses_np.shape}",
                                "stack the candidates' 4x4 world poses into one array")
    model.eval()
    generator = torch.Generator().manual_seed(seed)
    cloud_t = torch.from_numpy(cloud_np)
    scores = []
    for i in range(0, len(poses_np), batch_size):
        pts, feats = qgeo_inputs(torch.from_numpy(poses_np[i : i + batch_size]), cloud_t, model.config, generator)
        scores.append(torch.sigmoid(model(pts, feats)))
    return (torch.cat(scores) if scores else torch.zeros(0)).numpy().astype(np.float32)
