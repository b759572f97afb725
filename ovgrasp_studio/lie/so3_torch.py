"""SO(3) in torch: the same functions and conventions as ``so3`` (read its docstring).

Everything is batched over leading dims, keeps the input's dtype (float32/float64) and device,
and is differentiable. Branches (small angle, near π) use ``torch.where`` on *sanitised* inputs,
so the branch that is not taken never produces inf/NaN that would poison gradients; ``exp`` and
``log`` have finite gradients at and near the identity.
"""

from __future__ import annotations

import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.lie._checks import check_torch_float, check_trailing
from ovgrasp_studio.lie.so3 import NEAR_PI_ANGLE, SMALL_ANGLE


def _check(x, name: str, trailing: tuple[int, ...]) -> None:
    check_torch_float(x, name)
    check_trailing(tuple(x.shape), trailing, name)


def hat(v: torch.Tensor) -> torch.Tensor:
    """``[..., 3]`` → skew-symmetric ``[..., 3, 3]`` with ``hat(v) @ x = v × x``."""
    _check(v, "v", (3,))
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([torch.stack([o, -z, y], -1), torch.stack([z, o, -x], -1), torch.stack([-y, x, o], -1)], -2)


def vee(m: torch.Tensor) -> torch.Tensor:
    """Inverse of ``hat`` on the skew part: ``[..., 3, 3]`` → ``[..., 3]``."""
    _check(m, "m", (3, 3))
    return 0.5 * torch.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1
    )


def exp(rotvec: torch.Tensor) -> torch.Tensor:
    """Rodrigues with Taylor coefficients below ``SMALL_ANGLE`` (written in θ², smooth at 0)."""
    _check(rotvec, "rotvec", (3,))
    theta2 = (rotvec * rotvec).sum(-1)
    small = theta2 < SMALL_ANGLE**2
    theta = torch.sqrt(torch.where(small, torch.ones_like(theta2), theta2))
    a = torch.where(small, 1 - theta2 / 6 + theta2**2 / 120, torch.sin(theta) / theta)
    half = theta / 2
    b = torch.where(small, 0.5 - theta2 / 24 + theta2**2 / 720, 0.5 * (torch.sin(half) / half) ** 2)
    k = hat(rotvec)
    eye = torch.eye(3, dtype=rotvec.dtype, device=rotvec.device).expand(k.shape)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def _angle_parts(r: torch.Tensor):
    """(w = sin θ·axis, s² = sin² θ, s, cos θ), with s's gradient kept finite at s = 0."""
    w = vee(r)
    s2 = (w * w).sum(-1)
    tiny = s2 < 1e-30
    s = torch.where(tiny, torch.zeros_like(s2), torch.sqrt(torch.where(tiny, torch.ones_like(s2), s2)))
    tr = r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2]
    c = torch.clamp(0.5 * (tr - 1), -1.0, 1.0)
    return w, s2, s, c


def log(r: torch.Tensor) -> torch.Tensor:
    """Rotation vector (angle in [0, π]) of ``[..., 3, 3]`` rotations, stable near 0 and near π."""
    _check(r, "R", (3, 3))
    w, s2, s, c = _angle_parts(r)
    theta = torch.atan2(s, c)
    small = theta < SMALL_ANGLE
    near_pi = theta > NEAR_PI_ANGLE
    generic_s = torch.where(small | near_pi, torch.ones_like(s), s)
    factor = torch.where(small, 1 + s2 / 6 + 3 * s2**2 / 40, theta / generic_s)
    out = factor[..., None] * w
    # Near π, rotvec = θ·a with a read from (R + Rᵀ)/2 = cos θ·I + (1 − cos θ)·a aᵀ.
    c_pi = torch.where(near_pi, c, -torch.ones_like(c))
    sym = 0.5 * (r + r.transpose(-1, -2))
    eye = torch.eye(3, dtype=r.dtype, device=r.device)
    aat = (sym - c_pi[..., None, None] * eye) / (1 - c_pi)[..., None, None]
    j = torch.argmax(torch.diagonal(aat, dim1=-2, dim2=-1), dim=-1)
    col = torch.gather(aat, -1, j[..., None, None].expand(*aat.shape[:-1], 1))[..., 0]
    col_n2 = (col * col).sum(-1, keepdim=True)
    col_n2 = torch.where(near_pi[..., None], col_n2, torch.ones_like(col_n2))
    axis = col / torch.sqrt(col_n2)
    sign = torch.where((axis * w).sum(-1) < 0, -torch.ones_like(c), torch.ones_like(c))
    out_pi = (sign * theta)[..., None] * axis
    return torch.where(near_pi[..., None], out_pi, out)


def rotation_angle(r: torch.Tensor) -> torch.Tensor:
    """Rotation angle in [0, π] (gradient 0, not NaN, at the identity)."""
    _check(r, "R", (3, 3))
    _, _, s, c = _angle_parts(r)
    return torch.atan2(s, c)


def geodesic_angle(r1: torch.Tensor, r2: torch.Tensor) -> torch.Tensor:
    """Geodesic distance (radians) between rotations: angle of R1ᵀ R2."""
    _check(r1, "R1", (3, 3))
    _check(r2, "R2", (3, 3))
    return rotation_angle(r1.transpose(-1, -2) @ r2)


def retract_right(r: torch.Tensor, rotvec: torch.Tensor) -> torch.Tensor:
    """One geodesic step in the body frame: R · exp(rotvec)."""
    _check(r, "R", (3, 3))
    return r @ exp(rotvec)


class _ProjectToSO3(torch.autograd.Function):
    """Special polar factor R of M = R·P with an analytic backward.

    torch's SVD backward divides by σᵢ² − σⱼ², which is inf at an exact rotation; the polar factor's
    derivative only involves σ'ᵢ + σ'ⱼ (σ' = singular values with the last one signed by det),
    from solving Ω P + P Ω = skew-part(Rᵀ dM) in the V basis.
    """

    @staticmethod
    def forward(ctx, m):
        u, sv, vh = torch.linalg.svd(m)
        d = torch.sign(torch.det(u @ vh))
        d = torch.where(d == 0, torch.ones_like(d), d)
        u = torch.cat([u[..., :2], u[..., 2:] * d[..., None, None]], dim=-1)
        r = u @ vh
        sp = torch.cat([sv[..., :2], sv[..., 2:] * d[..., None]], dim=-1)
        ctx.save_for_backward(r, vh, sp)
        return r

    @staticmethod
    def backward(ctx, g):
        r, vh, sp = ctx.saved_tensors
        v = vh.transpose(-1, -2)
        denom = sp[..., :, None] + sp[..., None, :]
        eye = torch.eye(3, dtype=torch.bool, device=g.device)
        # The diagonal cancels in C − Cᵀ; a safe value there avoids 0/0 for rank-deficient M.
        denom = torch.where(eye, torch.ones_like(denom), denom)
        denom = torch.where(denom.abs() < 1e-12, torch.full_like(denom, 1e-12), denom)
        c = (vh @ r.transpose(-1, -2) @ g @ v) / denom
        return r @ v @ (c - c.transpose(-1, -2)) @ vh


def project_to_so3(m: torch.Tensor) -> torch.Tensor:
    """Closest rotation in Frobenius norm; differentiable even at exact rotations."""
    _check(m, "M", (3, 3))
    return _ProjectToSO3.apply(m)


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(x, y, z, w) quaternions ``[..., 4]`` → rotations; q is normalised first."""
    _check(q, "q", (4,))
    x, y, z, w = (q / q.norm(dim=-1, keepdim=True)).unbind(-1)
    return torch.stack(
        [
            torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            torch.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            torch.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def random_rotations(
    n: int, generator: torch.Generator | None = None, dtype: torch.dtype = torch.float32, device=None
) -> torch.Tensor:
    """``n`` Haar-uniform rotations ``[n, 3, 3]``; ``generator=None`` uses torch's global RNG."""
    if int(n) != n or n < 0:
        raise InvalidInputError(f"n = {n!r} is not a non-negative integer", "pass the number of rotations wanted")
    if device is None and generator is not None:
        device = generator.device
    q = torch.randn(int(n), 4, generator=generator, dtype=torch.float64, device=device)
    identity = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=q.dtype, device=q.device)
    q = torch.where(q.norm(dim=-1, keepdim=True) == 0, identity, q)  # measure-zero event, kept well defined
    return quaternion_to_matrix(q).to(dtype)


def matrix_to_6d(r: torch.Tensor) -> torch.Tensor:
    """First two columns of R, concatenated: ``[..., 6]``."""
    _check(r, "R", (3, 3))
    return torch.cat([r[..., :, 0], r[..., :, 1]], dim=-1)


def matrix_from_6d(x: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Gram–Schmidt on ``[..., 6]``; norms are clamped at ``eps`` so degenerate network outputs stay finite."""
    _check(x, "x", (6,))
    a1, a2 = x[..., :3], x[..., 3:]
    b1 = a1 / a1.norm(dim=-1, keepdim=True).clamp_min(eps)
    a2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = a2 / a2.norm(dim=-1, keepdim=True).clamp_min(eps)
    return torch.stack([b1, b2, torch.linalg.cross(b1, b2, dim=-1)], dim=-1)

