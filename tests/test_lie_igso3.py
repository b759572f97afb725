"""IGSO(3) density functions against independent references: high-precision series, quadrature,
finite differences, a simulated Brownian motion, and the Haar limit."""

import mpmath
import numpy as np
import pytest
import torch
from scipy import integrate

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.lie import igso3, igso3_torch, so3


def _series_reference(omega: float, sigma: float) -> float:
    """The defining series summed term by term in 200-digit arithmetic (FrameDiff's expression);
    the terms are O(l) and cancel down to ~1e-84 at σ = 0.15, ω = 3, hence the digits."""
    with mpmath.workdps(200):
        w, s, total, l = mpmath.mpf(omega), mpmath.mpf(sigma), mpmath.mpf(0), 0
        while True:
            weight = (2 * l + 1) * mpmath.exp(-l * (l + 1) * s**2 / 2)
            total += weight * mpmath.sin((l + mpmath.mpf(1) / 2) * w) / mpmath.sin(w / 2)
            if weight < mpmath.mpf(10) ** -150:
                return total
            l += 1


@pytest.mark.parametrize("sigma", [0.15, 0.4, 0.69, 0.71, 1.0, 2.5])
def test_expansion_matches_high_precision_series(sigma):
    for omega in [1e-6, 1e-3, 0.1, 0.5, 1.5, 2.5, 3.0]:
        ref = _series_reference(omega, sigma)
        got = igso3.expansion(omega, sigma)
        assert abs(got - float(ref)) <= 1e-11 * float(ref), (omega, got, ref)


def test_both_evaluation_branches_agree_across_the_switch():
    # Outside the ranges where each is used, the cosine series loses relative precision where
    # f(π)/f(0) is tiny (σ < 0.6) and the wrapped form's |k| = 1 terms cancel at ω < 1e-4 (σ > 0.7).
    omega = np.linspace(1e-3, np.pi, 400)
    for sigma in [0.6, 0.8, 1.0, 1.2]:
        s = np.full_like(omega, sigma)
        lw, dw = igso3._wrapped(np.clip(omega, igso3.OMEGA_FLOOR, np.pi), s)
        ls, ds = igso3._series(omega, s, 60)
        np.testing.assert_allclose(lw, ls, atol=1e-9)
        np.testing.assert_allclose(dw, ds, atol=1e-6 * np.abs(ds).max())
    # Just below the switch the wrapped form is still exact at the tiniest angles.
    tiny = np.array([1e-8, 1e-6, 1e-4])
    np.testing.assert_allclose(igso3.dlog_expansion(tiny, 0.69), igso3._series(tiny, np.full(3, 0.69), 60)[1], rtol=1e-6)


@pytest.mark.parametrize("sigma", [0.01, 0.05, 0.3, 0.7, 1.0, 2.0, 5.0])
def test_angle_pdf_integrates_to_one(sigma):
    total, _ = integrate.quad(lambda w: igso3.angle_pdf(w, sigma), 0, np.pi, points=[sigma], limit=200)
    assert abs(total - 1) < 1e-8


def test_grid_evaluation_equals_pointwise_evaluation():
    omegas = np.linspace(0, np.pi, 50)
    sigmas = np.array([0.02, 0.3, 0.7, 1.5])
    lg, dg = igso3.log_expansion_grid(omegas, sigmas)
    lp, dp = igso3.log_expansion_and_dlog(omegas[None, :], sigmas[:, None])
    np.testing.assert_allclose(lg, lp, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dg, dp, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("sigma", [0.02, 0.1, 0.5, 0.69, 0.71, 1.2, 3.0])
def test_dlog_matches_finite_difference_of_log_density(sigma):
    omega = np.linspace(0.02, np.pi - 0.02, 60)
    h = 1e-5 * min(1.0, sigma)
    def log_f(w):
        return igso3.log_expansion_and_dlog(w, sigma)[0]

    numeric = (log_f(omega + h) - log_f(omega - h)) / (2 * h)
    analytic = igso3.dlog_expansion(omega, sigma)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-6 * np.abs(analytic).max())


def test_small_sigma_is_a_gaussian_rotation_vector():
    # f ~ exp(-ω²/2σ²): the rotation vector is N(0, σ² I₃), and the score is -v/σ² near 0.
    sigma, omega = 0.02, np.linspace(0, 0.1, 11)
    ratio = np.exp(igso3.log_expansion_and_dlog(omega, sigma)[0] - igso3.log_expansion_and_dlog(0.0, sigma)[0])
    np.testing.assert_allclose(ratio, np.exp(-(omega**2) / (2 * sigma**2)) * igso3._omega_over_sin_half(np.maximum(omega, 1e-8)) / 2, rtol=1e-6)
    v = np.array([[0.0, 0.0, 1e-9], [0.01, -0.02, 0.005]])
    np.testing.assert_allclose(igso3.score(v, sigma), -v / sigma**2, rtol=2e-3)


def test_large_sigma_tends_to_haar_angle_density():
    omega = np.linspace(0, np.pi, 200)
    for sigma, tol in [(2.0, 0.05), (3.0, 5e-4), (4.0, 5e-7), (6.0, 1e-13)]:
        assert np.abs(igso3.angle_pdf(omega, sigma) - igso3.haar_angle_pdf(omega)).max() < tol


def _log_density_of_rotation(r, sigma):
    return igso3.log_expansion_and_dlog(so3.rotation_angle(r), sigma)[0]


@pytest.mark.parametrize("sigma", [0.05, 0.3, 0.9, 2.0])
def test_score_is_the_lie_algebra_gradient_of_the_log_density(sigma):
    rng = np.random.default_rng(0)
    axis = rng.standard_normal((6, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angles = np.array([0.5, 1.0, 2.0, 3.0, 3.1, 4.0]) * min(1.0, sigma * 2)
    angles[-2:] = [np.pi - 0.05, np.pi + 0.4]  # near π, and a vector longer than π
    v = axis * angles[:, None]
    r = so3.exp(v)
    h = 1e-6
    numeric = np.zeros_like(v)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        plus = _log_density_of_rotation(r @ so3.exp(e), sigma)
        minus = _log_density_of_rotation(r @ so3.exp(-e), sigma)
        numeric[:, i] = (plus - minus) / (2 * h)
    analytic = igso3.score(v, sigma)
    rel = np.linalg.norm(analytic - numeric, axis=1) / np.maximum(np.linalg.norm(analytic, axis=1), 1e-3)
    assert rel.max() < 1e-3, rel


def test_brownian_motion_on_so3_has_the_igso3_angle_density():
    """Checks the σ convention physically: M small body-frame Gaussian steps of variance dt reach σ² = M·dt."""
    from scipy import stats

    rng = np.random.default_rng(1)
    n, steps, sigma = 3000, 200, 0.8
    r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    step = sigma / np.sqrt(steps)
    for _ in range(steps):
        r = so3.retract_right(r, step * rng.standard_normal((n, 3)))
    angles = so3.rotation_angle(r)
    grid = np.linspace(0, np.pi, 4001)
    cdf = integrate.cumulative_trapezoid(igso3.angle_pdf(grid, sigma), grid, initial=0)
    assert stats.kstest(angles, lambda w: np.interp(w, grid, cdf)).pvalue > 0.01
    wrong = integrate.cumulative_trapezoid(igso3.angle_pdf(grid, sigma / np.sqrt(2)), grid, initial=0)
    assert stats.kstest(angles, lambda w: np.interp(w, grid, wrong)).pvalue < 1e-6  # Leach's ε would fail


@pytest.mark.parametrize("dtype,rtol", [(torch.float64, 1e-12), (torch.float32, 1e-5)])
def test_torch_score_and_dlog_match_numpy(dtype, rtol):
    rng = np.random.default_rng(2)
    v = (rng.standard_normal((200, 3)) * 1.5).astype(np.float32 if dtype == torch.float32 else np.float64)
    sigma = rng.choice([0.03, 0.3, 0.69, 0.71, 1.0, 2.5], size=200)
    got = igso3_torch.score(torch.tensor(v, dtype=dtype), torch.tensor(sigma))
    want = igso3.score(v.astype(np.float64), sigma)
    assert got.dtype == dtype
    # float32 rounds |v| by ~2e-7, which moves small scores near ω = π; compare on one global scale.
    assert np.abs(got.numpy() - want).max() <= rtol * 10 * np.abs(want).max()
    omega = torch.linspace(0, np.pi, 50, dtype=torch.float64)
    np.testing.assert_allclose(igso3_torch.dlog_expansion(omega, 0.4).numpy(), igso3.dlog_expansion(omega.numpy(), 0.4), rtol=1e-12, atol=1e-12)


def test_torch_score_gradient_is_finite():
    v = torch.tensor([[0.0, 0.0, 0.0], [1e-9, 0.0, 0.0], [0.2, 0.1, -0.3], [0.0, 0.0, np.pi - 1e-4]], requires_grad=True)
    igso3_torch.score(v, torch.tensor([0.1, 0.1, 0.9, 1.5])).sum().backward()
    assert torch.isfinite(v.grad).all()


def test_bad_arguments_raise():
    with pytest.raises(InvalidInputError, match="sigma"):
        igso3.expansion(1.0, 0.0)
    with pytest.raises(InvalidInputError, match="omega"):
        igso3.expansion(4.0, 0.5)
    with pytest.raises(InvalidInputError, match="l_max"):
        igso3.expansion(1.0, 1.0, l_max=5)
