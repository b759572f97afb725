"""The grasp generator: PointNet++ encoder + denoiser + the noise schedule they were trained with."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from ovgrasp_studio.generation.denoiser import Denoiser, DenoiserConfig, PreparedContext
from ovgrasp_studio.generation.pointnet2 import EncoderConfig, PointNet2Encoder
from ovgrasp_studio.generation.schedule import NoiseSchedule, ScheduleConfig


@dataclass(frozen=True)
class GeneratorConfig:
    """Everything needed to rebuild the generator; saved beside its weights."""

    num_points: int = 4096          # the cloud is resampled to this many points (the paper's 4096)
    scale_m: float = 0.1            # metres per normalised unit (frames.py)
    canonical_yaw: bool = True      # turn the cloud's principal horizontal axis onto +x (frames.py)
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    denoiser: DenoiserConfig = field(default_factory=DenoiserConfig)
    schedule: ScheduleConfig = field(default_factory=ScheduleConfig)


class GraspDiffusionModel(nn.Module):
    """eps_theta(G_s, s, c) with c = PointNet++(P): ``encode`` once per cloud, ``denoise`` per step."""

    def __init__(self, config: GeneratorConfig = GeneratorConfig()):
        super().__init__()
        self.config = config
        self.encoder = PointNet2Encoder(config.encoder, config.scale_m)
        self.denoiser = Denoiser(config.denoiser, config.encoder.context_dim, config.encoder.token_dim)
        self.schedule = NoiseSchedule(config.schedule)

    def encode(self, cloud_norm: torch.Tensor) -> PreparedContext:
        """(B, N, 3) clouds in the normalised frame -> per-cloud context for the denoiser."""
        return self.denoiser.prepare(self.encoder(cloud_norm))

    def denoise(self, poses_norm: torch.Tensor, s: torch.Tensor, ctx: PreparedContext) -> torch.Tensor:
        """(B, K, 4, 4) noisy normalised TCP poses at times s (), (B,) or (B, K) -> (B, K, 6) = [eps_t, eps_R]."""
        raw = self.denoiser(poses_norm, s, ctx)
        if not self.config.denoiser.precondition_rotation:
            return raw
        c_out = self.schedule.rotation_output_scale(s)
        c_out = c_out[..., None] if c_out.ndim == 2 else c_out.reshape(-1, 1, 1)   # (B, K, 1) or (B|1, 1, 1)
        return torch.cat([raw[..., :3], raw[..., 3:] * c_out], -1)

    def forward(self, cloud_norm: torch.Tensor, poses_norm: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        return self.denoise(poses_norm, s, self.encode(cloud_norm))


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def tiny_generator_config(num_points: int = 256) -> GeneratorConfig:
    """A ~130k-parameter generator for tests and smoke runs (same code paths, small sizes)."""
    return GeneratorConfig(
        num_points=num_points,
        encoder=EncoderConfig(sa1_centres=64, sa1_radius_m=0.02, sa1_samples=16, sa1_mlp=(16, 16, 32),
                              sa2_centres=16, sa2_radius_m=0.05, sa2_samples=16, sa2_mlp=(32, 32, 64),
                              global_mlp=(64, 64)),
        denoiser=DenoiserConfig(width=64, depth=2, heads=2, mlp_ratio=2),
    )
