"""SO(3) numpy functions: exp/log round trips (random, near 0, near π), projection, sampling, 6-D."""

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.lie import igso3, so3


def _rotvecs(rng, n, angles):
    axis = rng.standard_normal((n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * np.asarray(angles)[..., None]


def _is_rotation(r, tol):
    eye = np.eye(3)
    return np.abs(r @ np.swapaxes(r, -1, -2) - eye).max() < tol and np.abs(np.linalg.det(r) - 1).max() < tol


def test_hat_is_cross_product_and_vee_inverts_it():
    rng = np.random.default_rng(0)
    v, x = rng.standard_normal((2, 50, 3))
    np.testing.assert_allclose((so3.hat(v) @ x[..., None])[..., 0], np.cross(v, x), atol=1e-14)
    np.testing.assert_allclose(so3.vee(so3.hat(v)), v, atol=0)


def test_exp_matches_scipy_and_is_a_rotation():
    rng = np.random.default_rng(1)
    v = _rotvecs(rng, 500, rng.uniform(0, 3 * np.pi, 500))
    r = so3.exp(v)
    np.testing.assert_allclose(r, Rotation.from_rotvec(v).as_matrix(), atol=1e-14)
    assert _is_rotation(r, 1e-13)


@pytest.mark.parametrize("dtype,tol", [(np.float64, 1e-6), (np.float32, 1e-4)])
def test_log_inverts_exp_random_and_near_zero(dtype, tol):
    rng = np.random.default_rng(2)
    angles = np.concatenate([rng.uniform(0, np.pi - 1e-3, 300), np.geomspace(1e-12, 1e-1, 100), [0.0]])
    v = _rotvecs(rng, angles.size, angles).astype(dtype)
    out = so3.log(so3.exp(v))
    assert out.dtype == dtype
    assert np.abs(out - v).max() < tol


@pytest.mark.parametrize("dtype,tol,gaps", [(np.float64, 1e-6, [1e-3, 1e-5, 1e-7, 1e-9]), (np.float32, 1e-4, [1e-2, 3e-3, 1e-3])])
def test_log_inverts_exp_near_pi(dtype, tol, gaps):
    rng = np.random.default_rng(3)
    angles = np.repeat(np.pi - np.asarray(gaps), 50)
    v = _rotvecs(rng, angles.size, angles).astype(dtype)
    assert np.abs(so3.log(so3.exp(v)) - v).max() < tol


def test_log_at_exactly_pi_gives_a_valid_rotation_vector():
    rng = np.random.default_rng(4)
    r = so3.exp(_rotvecs(rng, 100, np.full(100, np.pi)))
    out = so3.log(r)
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), np.pi, atol=1e-12)
    np.testing.assert_allclose(so3.exp(out), r, atol=1e-12)
    np.testing.assert_allclose(so3.log(np.diag([1.0, -1.0, -1.0])), [np.pi, 0, 0], atol=1e-15)


def test_log_of_single_matrix_and_identity():
    assert so3.log(np.eye(3)).shape == (3,)
    np.testing.assert_array_equal(so3.log(np.eye(3)), 0.0)
    np.testing.assert_allclose(so3.log(so3.exp([0.0, 0.0, 3.0])), [0, 0, 3.0], atol=1e-14)


def test_angles_and_geodesic_distance():
    rng = np.random.default_rng(5)
    v = _rotvecs(rng, 200, rng.uniform(0, np.pi, 200))
    np.testing.assert_allclose(so3.rotation_angle(so3.exp(v)), np.linalg.norm(v, axis=1), atol=1e-12)
    r1, r2 = so3.random_rotations(100, rng), so3.random_rotations(100, rng)
    d = so3.geodesic_angle(r1, r2)
    np.testing.assert_allclose(d, so3.geodesic_angle(r2, r1), atol=1e-12)
    np.testing.assert_allclose(d, np.linalg.norm(so3.log(np.swapaxes(r1, -1, -2) @ r2), axis=-1), atol=1e-12)
    # Right-invariant: rotating both by the same S on the left or right keeps the distance.
    s = so3.random_rotations(1, rng)[0]
    np.testing.assert_allclose(so3.geodesic_angle(s @ r1, s @ r2), d, atol=1e-12)


def test_retract_right_is_body_frame():
    rng = np.random.default_rng(6)
    r, xi = so3.random_rotations(10, rng), rng.normal(size=(10, 3)) * 0.3
    out = so3.retract_right(r, xi)
    np.testing.assert_allclose(np.swapaxes(r, -1, -2) @ out, so3.exp(xi), atol=1e-14)


def test_project_to_so3_recovers_rotation_and_fixes_reflections():
    rng = np.random.default_rng(7)
    r = so3.random_rotations(50, rng)
    noisy = r + 1e-3 * rng.standard_normal(r.shape)
    p = so3.project_to_so3(noisy)
    assert _is_rotation(p, 1e-12)
    assert so3.geodesic_angle(p, r).max() < 5e-3
    np.testing.assert_allclose(so3.project_to_so3(r), r, atol=1e-13)  # idempotent
    reflected = r @ np.diag([2.0, 1.5, -1.0])
    assert _is_rotation(so3.project_to_so3(reflected), 1e-12)
    # Frobenius-optimal: no random rotation is closer than the projection.
    m = rng.standard_normal((3, 3))
    best = np.linalg.norm(so3.project_to_so3(m) - m)
    assert np.all(np.linalg.norm(so3.random_rotations(2000, rng) - m, axis=(1, 2)) >= best - 1e-12)
    with pytest.raises(InvalidInputError):
        so3.project_to_so3(np.full((3, 3), np.nan))


def test_random_rotations_are_seeded_and_haar_uniform():
    a = so3.random_rotations(4000, np.random.default_rng(8))
    np.testing.assert_array_equal(a, so3.random_rotations(4000, np.random.default_rng(8)))
    assert _is_rotation(a, 1e-12)
    angles = so3.rotation_angle(a)
    assert stats.kstest(angles, igso3.haar_angle_cdf).pvalue > 0.01
    # Haar measure: the first column is uniform on the sphere, so its mean is ~0.
    assert np.abs(a[:, :, 0].mean(axis=0)).max() < 0.05
    with pytest.raises(InvalidInputError):
        so3.random_rotations(3, generator=8)


def test_6d_representation_round_trip_and_gram_schmidt():
    rng = np.random.default_rng(9)
    r = so3.random_rotations(100, rng)
    x = so3.matrix_to_6d(r)
    assert x.shape == (100, 6)
    np.testing.assert_array_equal(x[:, :3], r[:, :, 0])
    np.testing.assert_allclose(so3.matrix_from_6d(x), r, atol=1e-14)
    # Scaled/skewed columns still give a rotation whose first column keeps its direction.
    out = so3.matrix_from_6d(x * 3.0 + np.concatenate([np.zeros((100, 3)), 0.5 * x[:, :3]], axis=1))
    assert _is_rotation(out, 1e-12)
    np.testing.assert_allclose(out, r, atol=1e-12)
    with pytest.raises(InvalidInputError):
        so3.matrix_from_6d([1.0, 0, 0, 2.0, 0, 0])


@pytest.mark.parametrize(
    "call",
    [lambda: so3.exp(np.zeros((4, 2))), lambda: so3.log(np.eye(4)), lambda: so3.hat("abc"), lambda: so3.vee(np.zeros(3))],
)
def test_wrong_shapes_raise_clear_errors(call):
    with pytest.raises(InvalidInputError, match="shape|dtype"):
        call()
