"""PointNet++ (Qi et al. 2017) in plain PyTorch: farthest-point sampling, ball query, set abstraction.

No compiled extension: sampling and grouping are written with batched tensor ops so the
encoder runs on any CPU. Inputs are clouds in the normalised object-centred frame
(``frames.py``), so radii given in metres are divided by the frame scale once, here.

The encoder returns a global context vector (the paper's ``c``) and the last local level's
tokens (centres + features), which the denoiser attends to: grasp quality is local.

Training speed (docs/generation.md, benchmarks/bench_training_speed.py): on a CPU a step is
bound by memory traffic, not arithmetic. The grouped activations of one batch (16 clouds x
512 centres x 32 neighbours x 64 channels) are 30-70 MB a tensor, larger than the caches, so
``grouped_max`` runs each cloud's MLP under activation checkpointing (its forward is redone in
backward while it is still in cache), pools with ``max(dim)`` (whose backward is a scatter,
where ``amax`` builds and divides tie masks of the whole tensor) and ``ball_query`` works on
cache-sized blocks of centres, and farthest-point sampling runs on one thread. The result is
the same network on the same inputs: indices are bit-identical, activations too, gradients
equal up to float summation order.
``SetAbstraction.reference = True`` (``PointNet2Encoder.use_reference_ops``) restores the
original one-shot code, the benchmark's baseline.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import torch
from torch import nn
from torch.utils.checkpoint import checkpoint

from ovgrasp_studio.errors import InvalidInputError


@contextmanager
def one_thread():
    """Run the enclosed torch ops on one thread, then restore the count (a ~0.2 us switch).

    For loops of many dependent tiny ops: on more threads each op wakes the pool's workers,
    and with OMP_WAIT_POLICY=PASSIVE (ovgrasp_studio.threads) or a busy core that wake-up
    costs more than the op (FPS: 0.41 s a batch at 2 threads vs 0.10-0.18 s at one).
    """
    n = torch.get_num_threads()
    if n == 1:
        yield
        return
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(n)


def farthest_point_sample(xyz: torch.Tensor, num_samples: int) -> torch.Tensor:
    """(B, N, 3) -> (B, num_samples) indices; deterministic, starting from point 0 as the reference does.

    The loop runs num_samples times over the whole batch; per-coordinate planes keep each
    iteration to a handful of kernels, which is what bounds the cost on a CPU. It runs on one
    thread (``one_thread``); ``farthest_point_loop`` is the same loop on the caller's threads.
    """
    with one_thread():
        return farthest_point_loop(xyz, num_samples)


def farthest_point_loop(xyz: torch.Tensor, num_samples: int) -> torch.Tensor:
    """``farthest_point_sample`` on however many threads torch has (the original code)."""
    b, n, _ = xyz.shape
    if not 0 < num_samples <= n:
        raise InvalidInputError(f"cannot pick {num_samples} farthest points out of {n}", "use fewer centres than points")
    planes = xyz.permute(2, 0, 1).contiguous()  # (3, B, N)
    idx = torch.empty(b, num_samples, dtype=torch.long, device=xyz.device)
    dist = torch.full((b, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
    farthest = torch.zeros(b, 1, dtype=torch.long, device=xyz.device)
    for i in range(num_samples):
        idx[:, i : i + 1] = farthest
        centre = torch.gather(planes, 2, farthest.unsqueeze(0).expand(3, b, 1))
        torch.minimum(dist, (planes - centre).square_().sum(0), out=dist)
        farthest = dist.argmax(-1, keepdim=True)
    return idx


def gather_points(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """points (B, N, C), idx (B, ...) -> (B, ..., C)."""
    b = points.shape[0]
    flat = idx.reshape(b, -1)
    out = torch.gather(points, 1, flat.unsqueeze(-1).expand(-1, -1, points.shape[-1]))
    return out.reshape(*idx.shape, points.shape[-1])


def ball_query_dense(xyz: torch.Tensor, centres: torch.Tensor, radius: float, max_samples: int) -> torch.Tensor:
    """(B, S, max_samples) indices of points within ``radius`` of each centre, in one shot.

    Like the reference CUDA kernel: the first ``max_samples`` in-radius points in index
    order, the empty slots padded with the first one found. FPS centres are cloud points, so
    they always have a neighbour; any other centre with none gets index 0, as the kernel
    leaves it. Index order is kept with a top-k on "index, or N if outside", far cheaper
    than sorting all N per centre. (cdist's matmul path errs by ~1e-6 in squared distance,
    which only matters for points exactly on the sphere.)
    """
    n = xyz.shape[1]
    k = min(max_samples, n)
    sq = torch.cdist(centres, xyz).square_()  # (B, S, N)
    order = torch.arange(n, dtype=xyz.dtype, device=xyz.device)
    key = torch.where(sq <= radius * radius, order, torch.tensor(float(n), dtype=xyz.dtype, device=xyz.device))
    idx = key.topk(k, dim=-1, largest=False, sorted=True).values.long()
    first = idx[..., :1].expand_as(idx)
    idx = torch.where(idx == n, first, idx)
    idx = torch.where(idx == n, torch.zeros_like(idx), idx)  # no neighbour at all: point 0, as the kernel leaves it
    if k < max_samples:  # fewer points than samples: repeat the first neighbour
        idx = torch.cat([idx, first[..., :1].expand(*idx.shape[:-1], max_samples - k)], -1)
    return idx


# Rows of centres per distance block: a (rows, N) float32 block of ~1 MB stays in a core's L2.
_BLOCK_ELEMENTS = 1 << 18


def ball_query(xyz: torch.Tensor, centres: torch.Tensor, radius: float, max_samples: int) -> torch.Tensor:
    """``ball_query_dense`` on blocks of centres: the same indices, bit for bit (tested).

    One cloud and ~256k distances at a time, so each block's distances, keys and top-k run in
    cache instead of streaming four (B, S, N) tensors (134 MB each at 16 x 512 x 4096) through
    memory. Each block computes the same cdist entries, so the in-radius decisions agree.
    """
    b, s, _ = centres.shape
    rows = max(1, _BLOCK_ELEMENTS // max(xyz.shape[1], 1))
    if b * s <= rows:
        return ball_query_dense(xyz, centres, radius, max_samples)
    return torch.cat([torch.cat([ball_query_dense(xyz[i : i + 1], centres[i : i + 1, j : j + rows], radius, max_samples)
                                 for j in range(0, s, rows)], 1) for i in range(b)], 0)


def shared_mlp(channels: list[int]) -> nn.Sequential:
    """Pointwise MLP (Linear + LayerNorm + ReLU) over the last dimension."""
    layers: list[nn.Module] = []
    for c_in, c_out in zip(channels[:-1], channels[1:]):
        layers += [nn.Linear(c_in, c_out), nn.LayerNorm(c_out), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


def _mlp_max(mlp: nn.Module, grouped: torch.Tensor) -> torch.Tensor:
    return mlp(grouped).max(dim=2).values


def grouped_max(mlp: nn.Module, grouped: torch.Tensor) -> torch.Tensor:
    """(B, S, k, C) groups -> (B, S, C_out): ``mlp(grouped).amax(dim=2)``, computed for speed.

    With autograd recording, one cloud at a time under activation checkpointing: only the
    pooled output is kept, and backward recomputes that cloud's activations (~4-17 MB, in
    cache) right before it needs them. ``max(dim)`` sends a tied maximum's gradient to one of
    the tied entries where ``amax`` splits it; ties come from padded or repeated neighbours
    (identical inputs, identical paths), so the summed gradients agree.
    """
    if not torch.is_grad_enabled() or grouped.shape[0] == 1:
        return _mlp_max(mlp, grouped)
    return torch.cat([checkpoint(_mlp_max, mlp, g, use_reentrant=False) for g in grouped.split(1)], 0)


class SetAbstraction(nn.Module):
    """Sample centres (FPS), group neighbours (ball query) in centre-relative coordinates, MLP, max-pool."""

    def __init__(self, num_centres: int, radius: float, max_samples: int, in_features: int, mlp: list[int]):
        super().__init__()
        self.num_centres, self.radius, self.max_samples = num_centres, radius, max_samples
        self.mlp = shared_mlp([in_features + 3, *mlp])
        self.out_features = mlp[-1]
        self.reference = False   # True: the original one-shot ops (the benchmark's baseline), same math

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None):
        sample = farthest_point_loop if self.reference else farthest_point_sample
        centre_idx = sample(xyz, min(self.num_centres, xyz.shape[1]))
        centres = gather_points(xyz, centre_idx)                              # (B, S, 3)
        query = ball_query_dense if self.reference else ball_query
        group_idx = query(xyz, centres, self.radius, self.max_samples)        # (B, S, k)
        # Relative coordinates divided by the radius: every level sees offsets in [-1, 1].
        grouped = (gather_points(xyz, group_idx) - centres.unsqueeze(2)) / self.radius
        if features is not None:
            grouped = torch.cat([grouped, gather_points(features, group_idx)], -1)
        if self.reference:
            return centres, self.mlp(grouped).amax(dim=2)
        return centres, grouped_max(self.mlp, grouped)


class GlobalSetAbstraction(nn.Module):
    """The final level: all points are one group around the origin (the cloud centroid)."""

    def __init__(self, in_features: int, mlp: list[int]):
        super().__init__()
        self.mlp = shared_mlp([in_features + 3, *mlp])
        self.out_features = mlp[-1]

    def forward(self, xyz: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat([xyz, features], -1)).amax(dim=1)


@dataclass(frozen=True)
class EncoderConfig:
    """Sizes of the encoder; radii in metres (objects 5-30 cm across)."""

    sa1_centres: int = 512
    sa1_radius_m: float = 0.02
    sa1_samples: int = 32
    sa1_mlp: tuple[int, ...] = (32, 32, 64)
    sa2_centres: int = 128
    sa2_radius_m: float = 0.05
    sa2_samples: int = 32
    sa2_mlp: tuple[int, ...] = (128, 128, 256)
    global_mlp: tuple[int, ...] = (256, 512)

    @property
    def context_dim(self) -> int:
        return self.global_mlp[-1]

    @property
    def token_dim(self) -> int:
        return self.sa2_mlp[-1]


@dataclass
class CloudEncoding:
    """What the encoder gives the denoiser: c (B, C), local tokens (B, M, 3) + (B, M, D), thinned cloud."""

    context: torch.Tensor
    token_xyz: torch.Tensor
    token_features: torch.Tensor
    points: torch.Tensor           # (B, S1, 3) first-level centres: the cloud, evenly thinned


class PointNet2Encoder(nn.Module):
    """Two local set-abstraction levels and a global one: (B, N, 3) normalised cloud -> CloudEncoding."""

    def __init__(self, config: EncoderConfig, frame_scale_m: float):
        super().__init__()
        self.config = config
        self.sa1 = SetAbstraction(config.sa1_centres, config.sa1_radius_m / frame_scale_m, config.sa1_samples, 0,
                                  list(config.sa1_mlp))
        self.sa2 = SetAbstraction(config.sa2_centres, config.sa2_radius_m / frame_scale_m, config.sa2_samples,
                                  self.sa1.out_features, list(config.sa2_mlp))
        self.sa3 = GlobalSetAbstraction(self.sa2.out_features, list(config.global_mlp))

    def use_reference_ops(self, on: bool = True) -> "PointNet2Encoder":
        """Run the original one-shot ball query and pooling (the training benchmark's "before")."""
        self.sa1.reference = self.sa2.reference = bool(on)
        return self

    def forward(self, xyz: torch.Tensor) -> CloudEncoding:
        if xyz.ndim != 3 or xyz.shape[-1] != 3:
            raise InvalidInputError(f"the encoder takes clouds of shape (B, N, 3), got {tuple(xyz.shape)}",
                                    "stack clouds of equal size into one (B, N, 3) tensor")
        xyz1, f1 = self.sa1(xyz, None)
        xyz2, f2 = self.sa2(xyz1, f1)
        return CloudEncoding(context=self.sa3(xyz2, f2), token_xyz=xyz2, token_features=f2, points=xyz1)
