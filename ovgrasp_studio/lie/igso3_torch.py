"""IGSO(3) log-density derivative and score in torch: the formulas and σ convention of ``igso3``.

Both evaluation branches run on every element and ``torch.where`` picks one; each branch gets σ
clamped into its own range first, so the unused branch stays finite and gradients stay clean.
The sums run in float64 whatever the input dtype (float32 loses ~1e-5 relative in the cosine
series) and the result is cast back to ω's dtype; the cost is a few dozen terms per element.
"""

from __future__ import annotations

import math

import torch

from ovgrasp_studio.lie._checks import check_torch_float, check_trailing
from ovgrasp_studio.lie.igso3 import DEFAULT_L_MAX, OMEGA_FLOOR, SERIES_MIN_SIGMA, WRAP_K, check_l_max

_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


def _half_cot_gap(omega):
    small = omega < 1e-2
    safe = torch.where(small, torch.ones_like(omega), omega)
    taylor = omega / 12 + omega**3 / 720 + omega**5 / 30240
    return torch.where(small, taylor, 1 / safe - 0.5 / torch.tan(safe / 2))


def _omega_over_sin_half(omega):
    small = omega < 1e-2
    safe = torch.where(small, torch.ones_like(omega), omega)
    return torch.where(small, 2 * (1 + omega**2 / 24 + 7 * omega**4 / 5760), safe / torch.sin(safe / 2))


def _wrapped(omega, sigma):
    k = torch.tensor([k for k in range(-WRAP_K, WRAP_K + 1) if k != 0], dtype=omega.dtype, device=omega.device)
    sign = 1 - 2 * torch.remainder(k, 2)
    w, s2 = omega[..., None], (sigma**2)[..., None]
    u = w - 2 * math.pi * k
    r = torch.exp(2 * math.pi * k * (w - math.pi * k) / s2)
    g_hat = 1 + (sign * (u / w) * r).sum(-1)
    tail = (sign * (2 * math.pi * k - w * u**2 / s2) * r).sum(-1)
    s2 = sigma**2
    log_f = (
        _LOG_SQRT_2PI + s2 / 8 - 3 * torch.log(sigma) - omega**2 / (2 * s2)
        + torch.log(_omega_over_sin_half(omega)) + torch.log(g_hat)
    )
    dlog = -omega / (s2 * g_hat) + tail / (omega**2 * g_hat) + _half_cot_gap(omega)
    return log_f, dlog


def _series(omega, sigma, l_max):
    l = torch.arange(l_max + 1, dtype=omega.dtype, device=omega.device)
    c = (2 * l + 1) * torch.exp(-l * (l + 1) * (sigma**2)[..., None] / 2)
    coef = torch.flip(torch.cumsum(torch.flip(c, [-1]), -1), [-1]) * torch.where(l == 0, 1.0, 2.0)
    mw = l * omega[..., None]
    f = (coef * torch.cos(mw)).sum(-1)
    df = -(coef * l * torch.sin(mw)).sum(-1)
    return torch.log(f), df / f


def log_expansion_and_dlog(omega: torch.Tensor, sigma: torch.Tensor, l_max: int = DEFAULT_L_MAX):
    """(log f, d/dω log f) for broadcastable ω ∈ [0, π] and σ > 0 tensors (σ is not range-checked here)."""
    check_torch_float(omega, "omega")
    l_max = check_l_max(l_max)
    out_dtype = omega.dtype
    sigma = torch.as_tensor(sigma, dtype=torch.float64, device=omega.device)  # a Python float stays exact
    omega = omega.to(torch.float64).clamp(OMEGA_FLOOR, math.pi)
    omega, sigma = torch.broadcast_tensors(omega, sigma)
    small = sigma < SERIES_MIN_SIGMA
    lw, dw = _wrapped(omega, sigma.clamp(max=SERIES_MIN_SIGMA))
    ls, ds = _series(omega, sigma.clamp(min=SERIES_MIN_SIGMA), l_max)
    return torch.where(small, lw, ls).to(out_dtype), torch.where(small, dw, ds).to(out_dtype)


def dlog_expansion(omega: torch.Tensor, sigma, l_max: int = DEFAULT_L_MAX) -> torch.Tensor:
    """d/dω log f(ω, σ)."""
    return log_expansion_and_dlog(omega, sigma, l_max)[1]


def canonical_rotvec(rotvec: torch.Tensor):
    """(unit axis, angle in [0, π]) of exp(rotvec); zero vectors get axis (0, 0, 1)."""
    check_torch_float(rotvec, "rotvec")
    check_trailing(tuple(rotvec.shape), (3,), "rotvec")
    n2 = (rotvec * rotvec).sum(-1, keepdim=True)
    zero = n2 == 0
    norm = torch.sqrt(torch.where(zero, torch.ones_like(n2), n2))
    z_axis = torch.tensor([0.0, 0.0, 1.0], dtype=rotvec.dtype, device=rotvec.device)
    axis = torch.where(zero, z_axis, rotvec / norm)
    omega = torch.remainder(torch.where(zero, torch.zeros_like(n2), norm), 2 * math.pi)[..., 0]
    flip = omega > math.pi
    return torch.where(flip[..., None], -axis, axis), torch.where(flip, 2 * math.pi - omega, omega)


def score(rotvec: torch.Tensor, sigma, l_max: int = DEFAULT_L_MAX) -> torch.Tensor:
    """Body-frame score d/dω log f(ω) · axis of IGSO(3)(σ) at exp(rotvec); σ broadcasts over rotvec[..., 0]."""
    axis, omega = canonical_rotvec(rotvec)
    # d log f/dω is odd in ω, so (d log f/dω)/ω is smooth: evaluating it at the floored angle
    # keeps score ≈ −v/σ² correct for |v| below OMEGA_FLOOR.
    ratio = dlog_expansion(omega, sigma, l_max) / omega.clamp_min(OMEGA_FLOOR)
    return ratio[..., None] * (axis * omega[..., None])
