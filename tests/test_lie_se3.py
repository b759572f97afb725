"""SE(3) numpy and torch: compose/inverse identities, point application, (R, t) packing, broadcasting."""

import numpy as np
import pytest
import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.lie import se3, se3_torch, so3


def _poses(rng, *batch):
    n = int(np.prod(batch))
    r = so3.random_rotations(n, rng).reshape(*batch, 3, 3)
    t = rng.normal(size=(*batch, 3))
    return se3.from_rt(r, t)


def test_from_rt_to_rt_round_trip_and_layout():
    rng = np.random.default_rng(0)
    r, t = so3.random_rotations(5, rng), rng.normal(size=(5, 3))
    tf = se3.from_rt(r, t)
    assert tf.shape == (5, 4, 4)
    np.testing.assert_array_equal(tf[:, 3], np.tile([0, 0, 0, 1.0], (5, 1)))
    r2, t2 = se3.to_rt(tf)
    np.testing.assert_array_equal(r2, r)
    np.testing.assert_array_equal(t2, t)
    assert se3.from_rt(np.eye(3), rng.normal(size=(7, 3))).shape == (7, 4, 4)  # R broadcasts


def test_compose_inverse_identities():
    rng = np.random.default_rng(1)
    a, b, c = _poses(rng, 20), _poses(rng, 20), _poses(rng, 20)
    eye = np.broadcast_to(np.eye(4), a.shape)
    np.testing.assert_allclose(se3.compose(a, se3.inverse(a)), eye, atol=1e-13)
    np.testing.assert_allclose(se3.compose(se3.inverse(a), a), eye, atol=1e-13)
    np.testing.assert_allclose(se3.inverse(se3.compose(a, b)), se3.compose(se3.inverse(b), se3.inverse(a)), atol=1e-13)
    np.testing.assert_allclose(se3.compose(se3.compose(a, b), c), se3.compose(a, se3.compose(b, c)), atol=1e-13)
    np.testing.assert_allclose(se3.inverse(a), np.linalg.inv(a), atol=1e-12)


def test_apply_matches_homogeneous_product_and_composition():
    rng = np.random.default_rng(2)
    a, b = _poses(rng, 1)[0], _poses(rng, 1)[0]
    p = rng.normal(size=(100, 3))
    hom = np.concatenate([p, np.ones((100, 1))], axis=1)
    np.testing.assert_allclose(se3.apply(a, p), (a @ hom.T).T[:, :3], atol=1e-13)
    np.testing.assert_allclose(se3.apply(se3.compose(a, b), p), se3.apply(a, se3.apply(b, p)), atol=1e-13)
    np.testing.assert_allclose(se3.apply(se3.inverse(a), se3.apply(a, p)), p, atol=1e-13)


def test_apply_broadcasts_k_poses_over_n_points():
    rng = np.random.default_rng(3)
    poses, p = _poses(rng, 4), rng.normal(size=(30, 3))
    out = se3.apply(poses[:, None], p[None])
    assert out.shape == (4, 30, 3)
    for k in range(4):
        np.testing.assert_allclose(out[k], se3.apply(poses[k], p), atol=1e-14)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_torch_matches_numpy_and_keeps_dtype(dtype):
    rng = np.random.default_rng(4)
    a, b = _poses(rng, 3, 2), _poses(rng, 3, 2)
    p = rng.normal(size=(3, 2, 3))
    ta, tb, tp = (torch.tensor(x, dtype=dtype) for x in (a, b, p))
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    for got, want in [
        (se3_torch.compose(ta, tb), se3.compose(a, b)),
        (se3_torch.inverse(ta), se3.inverse(a)),
        (se3_torch.apply(ta, tp), se3.apply(a, p)),
        (se3_torch.from_rt(*se3_torch.to_rt(ta)), a),
    ]:
        assert got.dtype == dtype
        np.testing.assert_allclose(got.numpy(), want, atol=tol)
    # Broadcasting K poses over N points as in numpy.
    assert se3_torch.apply(ta.reshape(6, 1, 4, 4), torch.zeros(1, 9, 3, dtype=dtype)).shape == (6, 9, 3)


def test_torch_inverse_is_differentiable():
    rng = np.random.default_rng(5)
    tf = torch.tensor(_poses(rng, 2), requires_grad=True)
    p = torch.tensor(rng.normal(size=(2, 3)))
    torch.autograd.gradcheck(lambda x: se3_torch.apply(se3_torch.inverse(x), p), (tf,))


def test_bad_shapes_raise():
    with pytest.raises(InvalidInputError, match="shape"):
        se3.apply(np.eye(3), np.zeros(3))
    with pytest.raises(InvalidInputError, match="shape"):
        se3.from_rt(np.eye(3), np.zeros(4))
    with pytest.raises(InvalidInputError, match="torch.Tensor"):
        se3_torch.inverse(np.eye(4))
