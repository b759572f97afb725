"""The denoiser eps_theta(G_s, s, c): noisy normalised TCP pose + diffusion time + cloud -> [eps_t, eps_R].

Each of the K candidate poses is a query token built from Fourier features of its TCP position
and of its rotation matrix's entries (high frequencies give the network the gain to resolve
the small offsets that matter at low noise). It is conditioned on the global context c (added,
then FiLM-modulating every MLP) and cross-attends to the encoder's local tokens, with a learned
per-head distance bias ``-w_h * |t - centre|^2`` so some heads look only near the grasp's TCP:
whether a pose is a good grasp depends on the geometry between the fingers. Optionally a
PointNet over the nearby cloud in the candidate's own hand frame (``HandFrameGeometry``) is
added. The candidates never attend to each other, so K is free and each is denoised on its own.

Keys and values depend on the cloud only: ``prepare`` computes them once per cloud and every
denoising step reuses them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from ovgrasp_studio.generation.pointnet2 import CloudEncoding


@dataclass(frozen=True)
class DenoiserConfig:
    width: int = 128
    depth: int = 3
    heads: int = 4
    mlp_ratio: int = 4
    fourier_bands: int = 6              # sin/cos of t * 2^k pi, k < bands: resolves mm-scale positions
    rotation_bands: int = 6             # sin/cos of R_ij * 2^k pi, k < bands, next to R's raw entries
    precondition_rotation: bool = True  # eps_R = c_out(sigma) * output (schedule.rotation_output_scale)
    hand_frame_points: int = 0          # nearest first-level centres seen from each hand frame (0: off)
    hand_frame_width: int = 64
    hand_frame_bands: int = 4


def sinusoidal_embedding(s: torch.Tensor, dim: int, max_period: float = 10_000.0) -> torch.Tensor:
    """Transformer-style embedding of a diffusion time s in [0, 1] (scaled to [0, 1000])."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=s.dtype, device=s.device) / half)
    angles = (1000.0 * s)[..., None] * freqs
    return torch.cat([angles.sin(), angles.cos()], -1)


def fourier_features(x: torch.Tensor, bands: int) -> torch.Tensor:
    """(..., D) -> (..., D * (1 + 2 * bands)): x, sin(2^k pi x), cos(2^k pi x)."""
    scales = (2.0 ** torch.arange(bands, dtype=x.dtype, device=x.device)) * math.pi
    angles = (x[..., None] * scales).flatten(-2)
    return torch.cat([x, angles.sin(), angles.cos()], -1)


@dataclass
class PreparedContext:
    """Per-cloud tensors shared by every step and every candidate."""

    cond: torch.Tensor                 # (B, W) projected global context
    points: torch.Tensor               # (B, P, 3) first-level centres, for HandFrameGeometry
    token_xyz: torch.Tensor            # (B, M, 3)
    keys: list[torch.Tensor]           # per block (B, H, M, W/H)
    values: list[torch.Tensor]


class CrossAttentionBlock(nn.Module):
    def __init__(self, width: int, heads: int, mlp_ratio: int):
        super().__init__()
        self.heads = heads
        self.norm_q = nn.LayerNorm(width)
        self.q = nn.Linear(width, width)
        self.kv = nn.Linear(width, 2 * width)
        self.out = nn.Linear(width, width)
        # softplus(-4 .. 1): from nearly global heads to ones that fade within ~1 unit (10 cm).
        self.locality = nn.Parameter(torch.linspace(-4.0, 1.0, heads))
        self.norm_mlp = nn.LayerNorm(width, elementwise_affine=False)
        self.film = nn.Linear(width, 2 * width)
        self.mlp = nn.Sequential(nn.Linear(width, mlp_ratio * width), nn.GELU(), nn.Linear(mlp_ratio * width, width))
        nn.init.zeros_(self.film.weight)
        nn.init.zeros_(self.film.bias)

    def keys_values(self, tokens: torch.Tensor):
        b, m, w = tokens.shape
        k, v = self.kv(tokens).view(b, m, 2, self.heads, w // self.heads).permute(2, 0, 3, 1, 4)
        return k, v

    def forward(self, h, t, cond, keys, values, token_xyz):
        """h (B, K, W) query tokens at TCP positions t (B, K, 3); cond (B, K, W)."""
        b, kq, w = h.shape
        q = self.q(self.norm_q(h)).view(b, kq, self.heads, w // self.heads).transpose(1, 2)
        dist2 = torch.cdist(t, token_xyz).square()                           # (B, K, M)
        bias = -F.softplus(self.locality)[None, :, None, None] * dist2[:, None]  # (B, H, K, M)
        att = F.scaled_dot_product_attention(q, keys, values, attn_mask=bias)
        h = h + self.out(att.transpose(1, 2).reshape(b, kq, w))
        scale, shift = self.film(cond).chunk(2, -1)
        return h + self.mlp(self.norm_mlp(h) * (1 + scale) + shift)


class HandFrameGeometry(nn.Module):
    """The cloud as seen from each candidate's hand: a PointNet over the ``num_points`` first-level
    centres nearest to its TCP, in its own frame, ``max_n MLP(R^T (p_n - t))``.

    Only relative geometry goes in (no world-frame features), so this path is unchanged when the
    world turns about the vertical with cloud and grasp; its output feeds the body-frame eps_R.
    Read from world-frame coordinates instead, "are the object's edges parallel to my fingers"
    needs products of R's entries with the cloud's orientation, which a toy run never learned.
    """

    def __init__(self, num_points: int, width: int, bands: int, out: int):
        super().__init__()
        self.num_points, self.bands = num_points, bands
        self.mlp = nn.Sequential(nn.Linear(3 + 6 * bands, width), nn.ReLU(inplace=True),
                                 nn.Linear(width, width), nn.ReLU(inplace=True))
        self.out = nn.Linear(width, out)

    def forward(self, rot, t, points):
        """rot (B, K, 3, 3), t (B, K, 3), points (B, P, 3) -> (B, K, out)."""
        b, k, _ = t.shape
        n = min(self.num_points, points.shape[1])
        near = torch.cdist(t, points).topk(n, dim=-1, largest=False).indices          # (B, K, n)
        picked = torch.gather(points, 1, near.reshape(b, k * n, 1).expand(-1, -1, 3)).view(b, k, n, 3)
        rel = (picked - t[:, :, None]) @ rot                                           # R^T (p - t)
        # ReLU, not GELU: on K x n pairs erf-GELU was the dearest op of a step.
        return self.out(self.mlp(fourier_features(rel, self.bands)).amax(dim=2))


class Denoiser(nn.Module):
    """eps_theta: (B, K, 4, 4) normalised TCP poses, (B, K) times, PreparedContext -> (B, K, 6)."""

    def __init__(self, config: DenoiserConfig, context_dim: int, token_dim: int):
        super().__init__()
        self.config = config
        w = config.width
        pose_in = 3 + 6 * config.fourier_bands + 9 * (1 + 2 * config.rotation_bands)
        self.pose_embed = nn.Sequential(nn.Linear(pose_in, w), nn.GELU(), nn.Linear(w, w))
        self.time_embed = nn.Sequential(nn.Linear(w, w), nn.GELU(), nn.Linear(w, w))
        self.context_proj = nn.Linear(context_dim, w)
        self.token_proj = nn.Linear(token_dim, w)
        self.token_pos = nn.Sequential(nn.Linear(3 + 6 * config.fourier_bands, w), nn.GELU(), nn.Linear(w, w))
        self.hand_frame = (HandFrameGeometry(config.hand_frame_points, config.hand_frame_width,
                                             config.hand_frame_bands, w) if config.hand_frame_points else None)
        self.blocks = nn.ModuleList(CrossAttentionBlock(w, config.heads, config.mlp_ratio) for _ in range(config.depth))
        self.head_norm = nn.LayerNorm(w)
        self.head = nn.Linear(w, 6)
        nn.init.zeros_(self.head.weight)   # start from eps_hat = 0 (DiT): no huge first losses under c_out
        nn.init.zeros_(self.head.bias)

    def prepare(self, encoding: CloudEncoding) -> PreparedContext:
        xyz = encoding.token_xyz
        tokens = self.token_proj(encoding.token_features) + self.token_pos(fourier_features(xyz, self.config.fourier_bands))
        kv = [blk.keys_values(tokens) for blk in self.blocks]
        return PreparedContext(cond=self.context_proj(encoding.context), points=encoding.points, token_xyz=xyz,
                               keys=[k for k, _ in kv], values=[v for _, v in kv])

    def forward(self, poses: torch.Tensor, s: torch.Tensor, ctx: PreparedContext) -> torch.Tensor:
        t = poses[..., :3, 3]
        rot = fourier_features(poses[..., :3, :3].flatten(-2), self.config.rotation_bands)
        feats = torch.cat([fourier_features(t, self.config.fourier_bands), rot], -1)
        if s.ndim < 2:  # one time per cloud (B,) or for everything ()
            s = s.reshape(-1, 1).expand(poses.shape[:2])
        cond = self.time_embed(sinusoidal_embedding(s, self.config.width)) + ctx.cond[:, None, :]
        h = self.pose_embed(feats) + cond
        if self.hand_frame is not None:
            h = h + self.hand_frame(poses[..., :3, :3], t, ctx.points)
        for blk, k, v in zip(self.blocks, ctx.keys, ctx.values):
            h = blk(h, t, cond, k, v, ctx.token_xyz)
        return self.head(self.head_norm(h))
