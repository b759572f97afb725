"""SE(3) in torch: the same functions and conventions as ``se3`` (4×4 homogeneous, batched,
differentiable, dtype and device kept)."""

from __future__ import annotations

import numpy as np
import torch

from ovgrasp_studio.lie._checks import check_torch_float, check_trailing


def _check(x, name: str, trailing: tuple[int, ...]) -> None:
    check_torch_float(x, name)
    check_trailing(tuple(x.shape), trailing, name)


def from_rt(r: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """``[..., 3, 3]`` rotations and ``[..., 3]`` translations (broadcast) → ``[..., 4, 4]``."""
    _check(r, "R", (3, 3))
    _check(t, "t", (3,))
    # numpy's shape arithmetic: torch.broadcast_shapes imports sympy on its first call (0.7 s of a cold run)
    batch = np.broadcast_shapes(tuple(r.shape[:-2]), tuple(t.shape[:-1]))
    top = torch.cat([r.expand(*batch, 3, 3), t.expand(*batch, 3)[..., None]], dim=-1)
    bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=top.dtype, device=top.device).expand(*batch, 1, 4)
    return torch.cat([top, bottom], dim=-2)


def to_rt(tf: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``[..., 4, 4]`` → (``[..., 3, 3]``, ``[..., 3]``) views."""
    _check(tf, "T", (4, 4))
    return tf[..., :3, :3], tf[..., :3, 3]


def compose(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a ∘ b (b applied first), broadcast over leading dims."""
    _check(a, "a", (4, 4))
    _check(b, "b", (4, 4))
    return a @ b


def inverse(tf: torch.Tensor) -> torch.Tensor:
    """Exact rigid inverse [[Rᵀ, −Rᵀ t], [0, 1]]."""
    r, t = to_rt(tf)
    rt = r.transpose(-1, -2)
    return from_rt(rt, -(rt @ t[..., None])[..., 0])


def apply(tf: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """R p + t for ``points [..., 3]``; leading dims of T and points broadcast."""
    _check(tf, "T", (4, 4))
    _check(points, "points", (3,))
    return (tf[..., :3, :3] @ points[..., None])[..., 0] + tf[..., :3, 3]
