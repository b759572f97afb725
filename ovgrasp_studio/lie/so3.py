"""SO(3) in numpy: hat/vee, exp/log, angles, projection, sampling, 6-D representation.

Conventions (shared with ``so3_torch``):
- A rotation is a 3×3 matrix acting on column vectors, batched over leading dims ``[..., 3, 3]``.
- A rotation vector is axis·angle, ``[..., 3]``; ``log`` returns the angle in [0, π].
  At exactly π the axis sign is arbitrary (both signs give the same rotation).
- ``hat(v) @ x == cross(v, x)``.
- Perturbations act on the right (body frame): ``retract_right(R, xi) = R @ exp(xi)``.
- The 6-D representation (Zhou et al. 2019) is the first two columns, ``[c0, c1]`` → ``[..., 6]``.
Functions keep float32 inputs in float32 and compute everything else in float64.
"""

from __future__ import annotations

import numpy as np

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.lie._checks import as_float_array, check_trailing

# Below this angle Rodrigues' coefficients use Taylor series (error < 1e-16 at 1e-2).
SMALL_ANGLE = 1e-2
# Above this angle log reads the axis from the symmetric part of R, where sin θ is small.
NEAR_PI_ANGLE = 5 * np.pi / 6


def hat(v) -> np.ndarray:
    """``[..., 3]`` → skew-symmetric ``[..., 3, 3]`` with ``hat(v) @ x = v × x``."""
    v = as_float_array(v, "v")
    check_trailing(v.shape, (3,), "v")
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = np.zeros_like(x)
    return np.stack([np.stack([o, -z, y], -1), np.stack([z, o, -x], -1), np.stack([-y, x, o], -1)], -2)


def vee(m) -> np.ndarray:
    """Inverse of ``hat`` on the skew part: ``[..., 3, 3]`` → ``[..., 3]``."""
    m = as_float_array(m, "m")
    check_trailing(m.shape, (3, 3), "m")
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1
    )


def exp(rotvec) -> np.ndarray:
    """Rodrigues: R = I + A·K + B·K², A = sin θ/θ, B = (1 − cos θ)/θ², K = hat(rotvec)."""
    v = as_float_array(rotvec, "rotvec")
    check_trailing(v.shape, (3,), "rotvec")
    theta2 = np.sum(v * v, axis=-1)
    theta = np.sqrt(theta2)
    small = theta < SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    # B written as 2 sin²(θ/2)/θ² avoids the cancellation in 1 − cos θ.
    a = np.where(small, 1 - theta2 / 6 + theta2**2 / 120, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24 + theta2**2 / 720, 0.5 * (np.sin(safe / 2) / (safe / 2)) ** 2)
    k = hat(v)
    eye = np.broadcast_to(np.eye(3, dtype=v.dtype), k.shape)
    return (eye + a[..., None, None] * k + b[..., None, None] * (k @ k)).astype(v.dtype)


def _angle_parts(r: np.ndarray):
    """(sin θ · axis, sin θ, cos θ) of rotation matrices, without acos."""
    w = vee(r)
    s = np.linalg.norm(w, axis=-1)
    c = np.clip(0.5 * (np.trace(r, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    return w, s, c


def log(r) -> np.ndarray:
    """Rotation vector of ``[..., 3, 3]`` rotations, angle in [0, π], stable near 0 and near π."""
    r = as_float_array(r, "R")
    check_trailing(r.shape, (3, 3), "R")
    w, s, c = _angle_parts(r)
    theta = np.arctan2(s, c)
    small = theta < SMALL_ANGLE
    near_pi = theta > NEAR_PI_ANGLE
    # Generic and small angles: rotvec = θ/sin θ · w; θ/sin θ expanded in s = sin θ near 0.
    safe_s = np.where(small | near_pi, 1.0, s)
    s2 = s * s
    factor = np.where(small, 1 + s2 / 6 + 3 * s2**2 / 40, theta / safe_s)
    out = factor[..., None] * w
    if np.any(near_pi):
        out[near_pi] = _log_near_pi(r[near_pi], w[near_pi], theta[near_pi], c[near_pi])
    return out.astype(r.dtype)


def _log_near_pi(r, w, theta, c):
    """Axis from (R + Rᵀ)/2 = cos θ·I + (1 − cos θ)·a aᵀ; its sign from the skew part w = sin θ·a."""
    sym = 0.5 * (r + np.swapaxes(r, -1, -2))
    aat = (sym - c[..., None, None] * np.eye(3)) / (1.0 - c)[..., None, None]
    diag = np.diagonal(aat, axis1=-2, axis2=-1)
    j = np.argmax(diag, axis=-1)
    col = np.take_along_axis(aat, j[..., None, None], axis=-1)[..., 0]  # a_j · a, |a_j|² ≥ 1/3
    axis = col / np.linalg.norm(col, axis=-1, keepdims=True)
    sign = np.where(np.sum(axis * w, axis=-1) < 0, -1.0, 1.0)
    return (sign * theta)[..., None] * axis


def rotation_angle(r) -> np.ndarray:
    """Rotation angle in [0, π] of ``[..., 3, 3]`` rotations."""
    r = as_float_array(r, "R")
    check_trailing(r.shape, (3, 3), "R")
    _, s, c = _angle_parts(r)
    return np.arctan2(s, c).astype(r.dtype)


def geodesic_angle(r1, r2) -> np.ndarray:
    """Geodesic distance (radians, [0, π]) between rotations: angle of R1ᵀ R2."""
    r1 = as_float_array(r1, "R1")
    r2 = as_float_array(r2, "R2")
    check_trailing(r1.shape, (3, 3), "R1")
    check_trailing(r2.shape, (3, 3), "R2")
    return rotation_angle(np.swapaxes(r1, -1, -2) @ r2)


def retract_right(r, rotvec) -> np.ndarray:
    """One geodesic step in the body frame: R · exp(rotvec)."""
    r = as_float_array(r, "R")
    check_trailing(r.shape, (3, 3), "R")
    return r @ exp(rotvec).astype(r.dtype)


def project_to_so3(m) -> np.ndarray:
    """Closest rotation in Frobenius norm (SVD, with the determinant fixed to +1)."""
    m = as_float_array(m, "M")
    check_trailing(m.shape, (3, 3), "M")
    if not np.all(np.isfinite(m)):
        raise InvalidInputError("M contains NaN or infinite values", "check the matrix that was passed for projection")
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    d = np.where(d == 0, 1.0, d)
    u = u.copy()
    u[..., :, 2] *= d[..., None]
    return (u @ vt).astype(m.dtype)


def quaternion_to_matrix(q) -> np.ndarray:
    """Unit quaternions ``[..., 4]`` in (x, y, z, w) order (scipy/Rerun) → rotations; q is normalised first."""
    q = as_float_array(q, "q")
    check_trailing(q.shape, (4,), "q")
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise InvalidInputError("a quaternion has zero norm", "pass non-zero quaternions in (x, y, z, w) order")
    x, y, z, w = np.moveaxis(q / n, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def random_rotations(n: int, generator: np.random.Generator) -> np.ndarray:
    """``n`` Haar-uniform rotations ``[n, 3, 3]`` (float64) from normalised Gaussian quaternions."""
    if not isinstance(generator, np.random.Generator):
        raise InvalidInputError(
            f"generator is a {type(generator).__name__}, expected numpy.random.Generator",
            "pass np.random.default_rng(seed) so the result is reproducible",
        )
    if int(n) != n or n < 0:
        raise InvalidInputError(f"n = {n!r} is not a non-negative integer", "pass the number of rotations wanted")
    q = generator.standard_normal((int(n), 4))
    q[np.linalg.norm(q, axis=-1) == 0] = (0.0, 0.0, 0.0, 1.0)  # measure-zero event, kept well defined
    return quaternion_to_matrix(q)


def matrix_to_6d(r) -> np.ndarray:
    """First two columns of R, concatenated: ``[..., 6] = [R[:, 0], R[:, 1]]``."""
    r = as_float_array(r, "R")
    check_trailing(r.shape, (3, 3), "R")
    return np.concatenate([r[..., :, 0], r[..., :, 1]], axis=-1)


def matrix_from_6d(x) -> np.ndarray:
    """Gram–Schmidt on the two 3-vectors in ``[..., 6]``; the third column is their cross product."""
    x = as_float_array(x, "x")
    check_trailing(x.shape, (6,), "x")
    a1, a2 = x[..., :3], x[..., 3:]
    n1 = np.linalg.norm(a1, axis=-1, keepdims=True)
    if np.any(n1 < 1e-12):
        raise InvalidInputError("a 6-D rotation has a zero first column", "the first three numbers must not all be 0")
    b1 = a1 / n1
    a2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    n2 = np.linalg.norm(a2, axis=-1, keepdims=True)
    if np.any(n2 < 1e-12):
        raise InvalidInputError("a 6-D rotation has parallel columns", "the two 3-vectors must not be parallel")
    b2 = a2 / n2
    return np.stack([b1, b2, np.cross(b1, b2)], axis=-1)
