"""SO(3) torch functions: agreement with numpy, dtypes, and finite/correct gradients near 0 and π."""

import numpy as np
import pytest
import torch

from ovgrasp_studio.lie import so3, so3_torch


def _rotvecs(rng, angles):
    axis = rng.standard_normal((len(angles), 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * np.asarray(angles)[:, None]


ANGLES = np.concatenate([[0.0], np.geomspace(1e-10, 1e-1, 30), np.linspace(0.1, 3.0, 60), np.pi - np.geomspace(1e-3, 1e-1, 10)])


@pytest.mark.parametrize("dtype,tol", [(torch.float64, 1e-12), (torch.float32, 1e-5)])
def test_torch_matches_numpy(dtype, tol):
    rng = np.random.default_rng(0)
    v = _rotvecs(rng, ANGLES)
    m = rng.normal(size=(20, 3, 3))
    tv, tm = torch.tensor(v, dtype=dtype), torch.tensor(m, dtype=dtype)
    r = so3.exp(v)
    tr = torch.tensor(r, dtype=dtype)
    pairs = [
        (so3_torch.hat(tv), so3.hat(v)),
        (so3_torch.vee(tm), so3.vee(m)),
        (so3_torch.exp(tv), r),
        (so3_torch.log(tr), so3.log(r)),
        (so3_torch.rotation_angle(tr), so3.rotation_angle(r)),
        (so3_torch.geodesic_angle(tr[:10], tr[10:20]), so3.geodesic_angle(r[:10], r[10:20])),
        (so3_torch.project_to_so3(tm), so3.project_to_so3(m)),
        (so3_torch.matrix_to_6d(tr), so3.matrix_to_6d(r)),
        (so3_torch.matrix_from_6d(so3_torch.matrix_to_6d(tr)), r),
        (so3_torch.retract_right(tr, tv), so3.retract_right(r, v)),
    ]
    for got, want in pairs:
        assert got.dtype == dtype
        np.testing.assert_allclose(got.numpy(), want, atol=tol * 10 if dtype == torch.float32 else tol)


@pytest.mark.parametrize("dtype,tol,gaps", [(torch.float64, 1e-6, [1e-3, 1e-6, 1e-9]), (torch.float32, 1e-4, [1e-2, 1e-3])])
def test_torch_log_exp_round_trip_near_zero_and_pi(dtype, tol, gaps):
    rng = np.random.default_rng(1)
    angles = np.concatenate([np.geomspace(1e-12, 1e-2, 20), np.repeat(np.pi - np.asarray(gaps), 20)])
    v = torch.tensor(_rotvecs(rng, angles), dtype=dtype)
    assert (so3_torch.log(so3_torch.exp(v)) - v).abs().max().item() < tol


def test_exp_and_log_gradients_are_finite_at_and_near_identity():
    for scale in [0.0, 1e-12, 1e-8, 1e-4, 1e-2]:
        v = torch.tensor([[0.3, -0.5, 0.8]], dtype=torch.float64) * scale
        v.requires_grad_(True)
        out = so3_torch.log(so3_torch.exp(v))
        (g,) = torch.autograd.grad((out * torch.tensor([[1.0, 2.0, 3.0]], dtype=torch.float64)).sum(), v)
        assert torch.isfinite(g).all()
        np.testing.assert_allclose(g.numpy(), [[1.0, 2.0, 3.0]], atol=1e-8)  # log∘exp = id
        r = torch.eye(3, dtype=torch.float64).requires_grad_(True)
        (gr,) = torch.autograd.grad(so3_torch.log(r).sum() + so3_torch.rotation_angle(r), r)
        assert torch.isfinite(gr).all()
    v32 = torch.zeros(5, 3, requires_grad=True)
    so3_torch.exp(v32).sum().backward()
    assert torch.isfinite(v32.grad).all()


def test_gradcheck_exp_log_near_pi_and_generic():
    rng = np.random.default_rng(2)
    v = torch.tensor(_rotvecs(rng, [1e-3, 0.7, 2.0, np.pi - 1e-2, np.pi - 0.3]), requires_grad=True)
    torch.autograd.gradcheck(so3_torch.exp, (v,))
    torch.autograd.gradcheck(lambda x: so3_torch.log(so3_torch.exp(x)), (v,))


def test_projection_gradient_is_correct_even_at_exact_rotations():
    # torch.linalg.svd's backward is NaN when singular values repeat (every exact rotation).
    rng = np.random.default_rng(3)
    r = torch.tensor(so3.random_rotations(3, rng), requires_grad=True)
    torch.autograd.gradcheck(so3_torch.project_to_so3, (r,))
    m = torch.tensor(rng.normal(size=(4, 3, 3)), requires_grad=True)
    torch.autograd.gradcheck(so3_torch.project_to_so3, (m,))
    refl = torch.tensor(so3.random_rotations(2, rng) @ np.diag([3.0, 2.0, -1.0]), requires_grad=True)
    torch.autograd.gradcheck(so3_torch.project_to_so3, (refl,))


def test_6d_gradients_and_degenerate_inputs_stay_finite():
    x = torch.tensor(np.random.default_rng(4).normal(size=(5, 6)), requires_grad=True)
    torch.autograd.gradcheck(so3_torch.matrix_from_6d, (x,))
    z = torch.zeros(2, 6, requires_grad=True)
    so3_torch.matrix_from_6d(z).sum().backward()
    assert torch.isfinite(z.grad).all()


def test_random_rotations_seeded_and_orthonormal():
    a = so3_torch.random_rotations(1000, torch.Generator().manual_seed(0), dtype=torch.float64)
    b = so3_torch.random_rotations(1000, torch.Generator().manual_seed(0), dtype=torch.float64)
    assert torch.equal(a, b)
    assert (a @ a.transpose(-1, -2) - torch.eye(3, dtype=torch.float64)).abs().max() < 1e-12
    assert (torch.det(a) - 1).abs().max() < 1e-12
    assert so3_torch.random_rotations(2).dtype == torch.float32
