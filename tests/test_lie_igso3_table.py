"""IGSO3Table: sampled angles follow the density, scores and score norms, perturbation, torch twins."""

import time

import numpy as np
import pytest
import torch
from scipy import integrate, stats

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.lie import IGSO3Table, igso3, so3, so3_torch

SIGMAS = np.array([0.01, 0.05, 0.1, 0.3, 0.7, 1.0, 1.5, 2.0, 4.0])


@pytest.fixture(scope="module")
def table():
    return IGSO3Table(SIGMAS)


def _exact_cdf(sigma):
    """Angle CDF by Simpson's rule on a fine grid of its own (not the table's grid or rule)."""
    knee = min(np.pi / 2, 10 * sigma)  # dense where the small-σ mass is
    grid = np.concatenate([np.linspace(0, knee, 20001), np.linspace(knee, np.pi, 5001)[1:]])
    values = integrate.cumulative_simpson(igso3.angle_pdf(grid, sigma), x=grid, initial=0)
    return lambda w: np.interp(w, grid, values)


def test_tables_shapes_and_normalisation(table):
    s, w = SIGMAS.size, 1001
    assert table.pdf.shape == table.cdf.shape == table.radial_score.shape == (s, w)
    assert table.omegas[0] == 0 and table.omegas[-1] == np.pi
    np.testing.assert_allclose(table.pdf_mass, 1, atol=1e-4)  # quadrature of an exact density
    assert np.all(np.diff(table.cdf, axis=1) >= 0) and np.all(table.cdf[:, -1] == 1)


@pytest.mark.parametrize("sigma", [0.01, 0.1, 0.7, 2.0])
def test_tabulated_cdf_matches_exact_cdf(table, sigma):
    i = int(table.sigma_index(sigma))
    w = np.linspace(0, np.pi, 3001)
    assert np.abs(table.angle_cdf(w, i) - _exact_cdf(sigma)(w)).max() < 5e-4


@pytest.mark.parametrize("sigma", [0.05, 0.1, 0.3, 0.7, 1.0, 2.0])
def test_sampled_angles_pass_ks_against_tabulated_and_exact_cdf(table, sigma):
    i = int(table.sigma_index(sigma))
    v = table.sample(i, 5000, np.random.default_rng(int(sigma * 1000)))
    angles = np.linalg.norm(v, axis=1)
    assert stats.kstest(angles, lambda w: table.angle_cdf(w, i)).pvalue > 0.01
    assert stats.kstest(angles, _exact_cdf(sigma)).pvalue > 0.01
    if sigma <= 1.0:  # the wrong σ is rejected, so the test has power (above 1 all σ look alike)
        assert stats.kstest(angles, _exact_cdf(sigma * 1.15)).pvalue < 0.01


def test_sample_axes_are_uniform_and_seeded(table):
    a = table.sample(3, 4000, np.random.default_rng(7))
    np.testing.assert_array_equal(a, table.sample(3, 4000, np.random.default_rng(7)))
    axes = a / np.linalg.norm(a, axis=1, keepdims=True)
    assert np.abs(axes.mean(axis=0)).max() < 0.05
    assert stats.kstest(axes[:, 2], stats.uniform(-1, 2).cdf).pvalue > 0.01  # Archimedes: z ~ U(-1, 1)


def test_large_sigma_samples_are_haar_uniform(table):
    v = table.sample(4.0, 5000, np.random.default_rng(3))
    assert stats.kstest(np.linalg.norm(v, axis=1), igso3.haar_angle_cdf).pvalue > 0.01


def test_off_grid_sigma_interpolates_between_rows(table):
    sigma = 0.5  # between 0.3 and 0.7
    angles = table.sample_angle(sigma, 6000, np.random.default_rng(4))
    assert stats.kstest(angles, _exact_cdf(sigma)).pvalue > 0.01
    per_sample = table.sample_angle(np.array([0.01, 4.0, 0.3]), None, np.random.default_rng(5))
    assert per_sample.shape == (3,) and per_sample[0] < 0.1 < per_sample[2] < per_sample[1] + 3


def test_score_matches_exact_function_and_monte_carlo_norm(table):
    rng = np.random.default_rng(6)
    for sigma in [0.05, 0.3, 1.0, 2.0]:
        i = int(table.sigma_index(sigma))
        v = table.sample(i, 20000, rng)
        s = table.score(v, i)
        np.testing.assert_allclose(s, igso3.score(v, sigma), rtol=1e-12, atol=1e-12)
        mc = np.mean(np.sum(s**2, axis=1))
        assert abs(mc / table.score_norm(i) - 1) < 0.05
    # Small σ: score ≈ −v/σ², so E‖s‖² ≈ 3/σ² − 1/2 and FrameDiff's scaling ≈ 1/σ.
    np.testing.assert_allclose(table.score_norm(0.01), 3 / 0.01**2 - 0.5, rtol=1e-5)
    np.testing.assert_allclose(table.score_scaling(0.01), 1 / 0.01, rtol=1e-4)
    # Radial score table equals the exact derivative on the grid.
    np.testing.assert_allclose(table.radial_score[4], igso3.dlog_expansion(table.omegas, SIGMAS[4]), rtol=1e-12, atol=1e-12)


def test_score_norm_interpolates_smoothly_off_grid(table):
    fine = IGSO3Table(np.array([0.4, 0.5, 0.6]))
    np.testing.assert_allclose(table.score_norm(0.5), fine.score_norm(1), rtol=0.03)  # grid rows 0.3 and 0.7
    assert table.score_norm(0.3) > table.score_norm(0.5) > table.score_norm(0.7)


def test_perturb_right_multiplies_by_the_sample(table):
    rng = np.random.default_rng(8)
    r = so3.random_rotations(12, rng).reshape(3, 4, 3, 3)
    noisy, v = table.perturb(r, 0.3, np.random.default_rng(9))
    assert noisy.shape == (3, 4, 3, 3) and v.shape == (3, 4, 3)
    np.testing.assert_allclose(np.swapaxes(r, -1, -2) @ noisy, so3.exp(v), atol=1e-13)
    np.testing.assert_allclose(so3.geodesic_angle(r, noisy), np.linalg.norm(v, axis=-1), atol=1e-12)
    per = np.array([[0.01] * 4, [1.0] * 4, [4.0] * 4])
    _, v2 = table.perturb(r, per, np.random.default_rng(9))
    assert np.linalg.norm(v2[0], axis=-1).max() < 0.1


def test_torch_sampling_scores_and_perturbation(table):
    g = torch.Generator().manual_seed(0)
    for sigma in [0.05, 1.0]:
        i = int(table.sigma_index(sigma))
        v = table.sample_torch(i, 5000, g, dtype=torch.float64)
        assert v.shape == (5000, 3) and v.dtype == torch.float64
        assert stats.kstest(v.norm(dim=1).numpy(), lambda w: table.angle_cdf(w, i)).pvalue > 0.01
        np.testing.assert_allclose(table.score_torch(v, i).numpy(), table.score(v.numpy(), i), rtol=1e-10, atol=1e-10)
    a = table.sample_torch(torch.tensor([0, 8, 3]), None, torch.Generator().manual_seed(1))
    b = table.sample_torch(torch.tensor([0, 8, 3]), None, torch.Generator().manual_seed(1))
    assert torch.equal(a, b) and a.dtype == torch.float32
    np.testing.assert_allclose(
        table.score_norm_torch(torch.tensor([0.01, 0.5, 4.0], dtype=torch.float64)).numpy(), table.score_norm([0.01, 0.5, 4.0]), rtol=1e-12
    )
    r = so3_torch.random_rotations(6, torch.Generator().manual_seed(2), dtype=torch.float64)
    noisy, v = table.perturb_torch(r, torch.tensor([0.1] * 6, dtype=torch.float64), torch.Generator().manual_seed(3))
    np.testing.assert_allclose((r.transpose(-1, -2) @ noisy).numpy(), so3.exp(v.numpy()), atol=1e-12)
    # A float32 copy of the grid's top σ rounds up by ~1e-8: still accepted.
    table.sample_torch(torch.tensor([4.0], dtype=torch.float32) * (1 + 5e-8), None)


def test_table_is_cheap_to_build():
    start = time.perf_counter()
    big = IGSO3Table(np.geomspace(0.01, 2.5, 1000), num_omega=1000)
    elapsed = time.perf_counter() - start
    assert big.pdf.shape == (1000, 1001)
    assert elapsed < 5.0, f"IGSO3Table(1000 σ × 1000 ω) took {elapsed:.2f} s"  # ~0.4 s on 2 busy cores


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda t: t.sample(5.0, 10, np.random.default_rng(0)), "range"),
        (lambda t: t.sample(0.001, 10, np.random.default_rng(0)), "range"),
        (lambda t: t.sample(99, 10, np.random.default_rng(0)), "index"),
        (lambda t: t.sample(0.3, None, np.random.default_rng(0)), "n is required"),
        (lambda t: t.sample(0.3, 10, 0), "Generator"),
        (lambda t: t.sample(np.array([0.1, 0.2]), 3, np.random.default_rng(0)), "shape"),
        (lambda t: t.score(np.zeros(4), 0.3), "shape"),
        (lambda t: t.sample_torch(torch.tensor([20]), None), "index"),
        (lambda t: t.sample_torch(torch.tensor([9.0]), None), "range"),
    ],
)
def test_bad_requests_raise_clear_errors(table, call, match):
    with pytest.raises(InvalidInputError, match=match):
        call(table)


@pytest.mark.parametrize("sigmas", [[0.3, 0.2], [0.1, 0.1], [], [0.0001, 0.1], [[0.1, 0.2]], [0.1, np.nan]])
def test_bad_sigma_grids_raise(sigmas):
    with pytest.raises(InvalidInputError):
        IGSO3Table(np.asarray(sigmas, dtype=float))
