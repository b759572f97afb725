"""IGSO(3) density of the rotation angle, its log-derivative and the score (numpy).

Convention for σ (the same as FrameDiff's ``eps``, *not* Leach et al.'s ε; σ = √2·ε_Leach):

    f(ω, σ) = Σ_{l≥0} (2l+1) exp(−l(l+1)σ²/2) sin((l+½)ω) / sin(ω/2)

is the density w.r.t. the normalised Haar measure of Brownian motion on SO(3) at time t = σ²
(rotation vector ≈ N(0, σ² I₃) for small σ). The marginal density of the angle ω ∈ [0, π] is
``angle_pdf = (1 − cos ω)/π · f``; as σ → ∞ it tends to the Haar angle density (1 − cos ω)/π.

Evaluation (exact to float64 rounding, no σ-dependent truncation to tune):
- σ ≥ ``SERIES_MIN_SIGMA``: the series above, rewritten as a cosine series
  f = C₀ + Σ_{m≥1} C_m cos(mω), C_m = 2 Σ_{l≥m} (2l+1) e^{−l(l+1)σ²/2} (Dirichlet kernel), so
  nothing is divided by sin(ω/2) and f' has no cancellation near 0. ``l_max`` terms suffice
  when e^{−l_max(l_max+1)σ²/2} is negligible; ``MIN_L_MAX`` guarantees < 1e-16 at the switch.
- σ < ``SERIES_MIN_SIGMA``: the same sum after Poisson summation (a wrapped Gaussian),
  f = √(2π) e^{σ²/8} σ⁻³ Σ_k (−1)^k (ω − 2πk) e^{−(ω−2πk)²/(2σ²)} / sin(ω/2),
  whose |k| ≤ 1 terms are the closed-form small-σ formula of Leach et al. (2022); ``WRAP_K``
  terms each side are kept, far more than float64 can see below the switch.

The score of IGSO(3)(σ) at a rotation R = exp(v), with respect to right (body-frame)
perturbations R·exp(δ), is d/dω log f(ω) · v/|v| (the (1 − cos ω) factor belongs to the
measure, not to the density on SO(3)).
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.lie._checks import as_float_array, check_trailing

SERIES_MIN_SIGMA = 0.7
WRAP_K = 2
DEFAULT_L_MAX = 40
MIN_L_MAX = 20
# Angles are floored here before dividing by ω or sin(ω/2); f is even, so the error is O(ω²/σ²).
OMEGA_FLOOR = 1e-8
_LOG_SQRT_2PI = 0.5 * np.log(2 * np.pi)


def check_sigma(sigma) -> np.ndarray:
    sigma = as_float_array(sigma, "sigma").astype(np.float64)
    if not np.all(np.isfinite(sigma)) or np.any(sigma <= 0):
        raise InvalidInputError("sigma must be finite and > 0", f"got values in [{np.min(sigma)}, {np.max(sigma)}]")
    return sigma


def check_l_max(l_max) -> int:
    if int(l_max) != l_max or l_max < MIN_L_MAX:
        raise InvalidInputError(f"l_max = {l_max!r} is too small", f"use an integer l_max ≥ {MIN_L_MAX}")
    return int(l_max)


def _check_omega(omega) -> np.ndarray:
    omega = as_float_array(omega, "omega").astype(np.float64)
    if not np.all(np.isfinite(omega)) or np.any(omega < 0) or np.any(omega > np.pi + 1e-9):
        raise InvalidInputError("rotation angles omega must lie in [0, π]", "wrap angles first, e.g. with so3.log")
    return np.clip(omega, OMEGA_FLOOR, np.pi)


def _half_cot_gap(omega):
    """1/ω − ½ cot(ω/2), Taylor below 1e-2 where the two terms cancel."""
    safe = np.where(omega < 1e-2, 1.0, omega)
    taylor = omega / 12 + omega**3 / 720 + omega**5 / 30240
    return np.where(omega < 1e-2, taylor, 1 / safe - 0.5 / np.tan(safe / 2))


def _omega_over_sin_half(omega):
    safe = np.where(omega < 1e-2, 1.0, omega)
    taylor = 2 * (1 + omega**2 / 24 + 7 * omega**4 / 5760)
    return np.where(omega < 1e-2, taylor, safe / np.sin(safe / 2))


def _wrapped(omega, sigma):
    """(log f, d log f/dω) from the wrapped-Gaussian form; inputs broadcast, ω already floored."""
    k = np.concatenate([np.arange(-WRAP_K, 0), np.arange(1, WRAP_K + 1)]).astype(np.float64)
    w, s2 = omega[..., None], (sigma**2)[..., None]
    sign = np.where(k % 2 == 0, 1.0, -1.0)
    u = w - 2 * np.pi * k
    r = np.exp(2 * np.pi * k * (w - np.pi * k) / s2)  # e^{(ω² − u²)/2σ²} ≤ 1 on [0, π]
    g_hat = 1 + np.sum(sign * (u / w) * r, axis=-1)  # G/ω, where G = Σ (−1)^k u e^{..}/e^{−ω²/2σ²}
    tail = np.sum(sign * (2 * np.pi * k - w * u**2 / s2) * r, axis=-1)  # (ωG' − G) without k = 0
    s2 = sigma**2
    log_f = (
        _LOG_SQRT_2PI + s2 / 8 - 3 * np.log(sigma) - omega**2 / (2 * s2)
        + np.log(_omega_over_sin_half(omega)) + np.log(g_hat)
    )
    dlog = -omega / (s2 * g_hat) + tail / (omega**2 * g_hat) + _half_cot_gap(omega)
    return log_f, dlog


def _cosine_coefficients(sigma, l_max):
    """C_m (m = 0..l_max) of f = Σ C_m cos(mω) for each σ: ``[..., l_max + 1]``."""
    l = np.arange(l_max + 1, dtype=np.float64)
    c = (2 * l + 1) * np.exp(-l * (l + 1) * (sigma**2)[..., None] / 2)
    tails = np.cumsum(c[..., ::-1], axis=-1)[..., ::-1]
    return tails * np.where(l == 0, 1.0, 2.0)


def _series(omega, sigma, l_max):
    """(log f, d log f/dω) from the cosine series; inputs broadcast."""
    coef = _cosine_coefficients(sigma, l_max)
    m = np.arange(l_max + 1, dtype=np.float64)
    mw = m * omega[..., None]
    f = np.sum(coef * np.cos(mw), axis=-1)
    df = -np.sum(coef * m * np.sin(mw), axis=-1)
    return np.log(f), df / f


def log_expansion_and_dlog(omega, sigma, l_max: int = DEFAULT_L_MAX):
    """(log f(ω, σ), d/dω log f(ω, σ)) for broadcastable ω ∈ [0, π] and σ > 0."""
    omega, sigma, l_max = _check_omega(omega), check_sigma(sigma), check_l_max(l_max)
    omega, sigma = np.broadcast_arrays(omega, sigma)
    log_f, dlog = np.empty(omega.shape), np.empty(omega.shape)
    small = sigma < SERIES_MIN_SIGMA
    log_f[small], dlog[small] = _wrapped(omega[small], sigma[small])
    log_f[~small], dlog[~small] = _series(omega[~small], sigma[~small], l_max)
    return log_f, dlog


def expansion(omega, sigma, l_max: int = DEFAULT_L_MAX) -> np.ndarray:
    """f(ω, σ): the IGSO(3) density on SO(3) w.r.t. normalised Haar measure, as a function of the angle."""
    return np.exp(log_expansion_and_dlog(omega, sigma, l_max)[0])


def dlog_expansion(omega, sigma, l_max: int = DEFAULT_L_MAX) -> np.ndarray:
    """d/dω log f(ω, σ): the magnitude (signed) of the score along the rotation axis."""
    return log_expansion_and_dlog(omega, sigma, l_max)[1]


def angle_pdf(omega, sigma, l_max: int = DEFAULT_L_MAX) -> np.ndarray:
    """Marginal density of the rotation angle on [0, π]: (1 − cos ω)/π · f(ω, σ)."""
    log_f = log_expansion_and_dlog(omega, sigma, l_max)[0]
    return (1 - np.cos(np.asarray(omega, dtype=np.float64))) / np.pi * np.exp(log_f)


def haar_angle_pdf(omega) -> np.ndarray:
    """Angle density of a uniform rotation, (1 − cos ω)/π: the σ → ∞ limit."""
    omega = _check_omega(omega)
    return (1 - np.cos(omega)) / np.pi


def haar_angle_cdf(omega) -> np.ndarray:
    """CDF of the uniform-rotation angle, (ω − sin ω)/π."""
    omega = as_float_array(omega, "omega").astype(np.float64)
    return (omega - np.sin(omega)) / np.pi


def canonical_rotvec(rotvec) -> tuple[np.ndarray, np.ndarray]:
    """(unit axis, angle in [0, π]) of the rotation exp(rotvec), for any |rotvec|.

    A zero vector gets the axis (0, 0, 1) and angle 0 (its score is 0 whatever the axis).
    """
    v = as_float_array(rotvec, "rotvec").astype(np.float64)
    check_trailing(v.shape, (3,), "rotvec")
    norm = np.linalg.norm(v, axis=-1)
    axis = np.where(norm[..., None] > 0, v / np.where(norm > 0, norm, 1.0)[..., None], [0.0, 0.0, 1.0])
    omega = np.mod(norm, 2 * np.pi)
    flip = omega > np.pi
    return np.where(flip[..., None], -axis, axis), np.where(flip, 2 * np.pi - omega, omega)


def score(rotvec, sigma, l_max: int = DEFAULT_L_MAX) -> np.ndarray:
    """Score ∇ log p of IGSO(3)(σ) at exp(rotvec) in the body-frame Lie algebra, ``[..., 3]``.

    ``sigma`` broadcasts against ``rotvec.shape[:-1]``. Exact (no table), so it is as accurate at
    σ = 0.01 as at σ = 3.
    """
    axis, omega = canonical_rotvec(rotvec)
    # d log f/dω is odd in ω, so (d log f/dω)/ω is smooth: evaluating it at the floored angle
    # keeps score ≈ −v/σ² correct for |v| below OMEGA_FLOOR.
    ratio = dlog_expansion(omega, sigma, l_max) / np.maximum(omega, OMEGA_FLOOR)
    return ratio[..., None] * (axis * omega[..., None])


def log_expansion_grid(omegas, sigmas, l_max: int = DEFAULT_L_MAX):
    """(log f, d log f/dω) on the outer grid ``[len(sigmas), len(omegas)]``.

    The same numbers as ``log_expansion_and_dlog`` on a meshgrid, but the series rows are one
    matrix product instead of a ``[S, W, l_max]`` temporary, so a 1000×1000 table takes ~0.1 s.
    """
    omegas = _check_omega(np.ravel(omegas))
    sigmas, l_max = check_sigma(np.ravel(sigmas)), check_l_max(l_max)
    log_f = np.empty((sigmas.size, omegas.size))
    dlog = np.empty_like(log_f)
    small = sigmas < SERIES_MIN_SIGMA
    if np.any(small):
        log_f[small], dlog[small] = _wrapped(omegas[None, :], sigmas[small, None])
    if np.any(~small):
        coef = _cosine_coefficients(sigmas[~small], l_max)  # [S, L]
        m = np.arange(l_max + 1, dtype=np.float64)
        mw = m[:, None] * omegas[None, :]  # [L, W]
        f = coef @ np.cos(mw)
        df = -(coef * m) @ np.sin(mw)
        log_f[~small], dlog[~small] = np.log(f), df / f
    return log_f, dlog
