"""Precomputed IGSO(3) tables on a σ grid: inverse-CDF sampling, scores, score norms, perturbation.

σ follows ``igso3`` (FrameDiff's convention: Brownian motion on SO(3) at time σ²).

- ω grid: ``num_omega + 1`` nodes ω_j = π (j/num_omega)², dense near 0 where small-σ mass lives.
  The CDF is the trapezoid integral of the exact pdf, divided by its last value so it ends at 1.
  Sampling interpolates it linearly (a piecewise-uniform angle density); with 1000 intervals the
  sampled CDF is within 3e-4 of the exact one for σ ≥ 0.01 and within 1e-5 for σ ≥ 0.3.
- ``sigma`` arguments: an *integer* (Python/numpy int, integer array or tensor) is an index into
  ``sigmas``; a *float* is a value of σ. Floats between grid values interpolate: sampling blends
  the two neighbouring quantile functions linearly in σ, ``score_norm`` is interpolated in
  log-log; ``score`` is always exact (it needs no table).
- ``perturb`` multiplies on the right: R_noisy = R · exp(v), v ~ IGSO(3)(σ) as a rotation vector.
  ``score`` at v is the score of R_noisy | R in the body frame (perturbations R_noisy · exp(δ)).
  Draw order: first the uniform variates for the angles, then the Gaussian axis directions.
"""

from __future__ import annotations

import numpy as np
import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.lie import igso3, igso3_torch, so3, so3_torch
from ovgrasp_studio.lie._checks import as_float_array, check_trailing

MIN_TABLE_SIGMA = 1e-3
# σ this far (relative) outside the grid is clamped, not refused: float32 copies of the ends round.
_RANGE_TOL = 1e-6


def _is_index(sigma) -> bool:
    if isinstance(sigma, torch.Tensor):
        return not sigma.is_floating_point()
    if isinstance(sigma, (bool, np.bool_)):
        raise InvalidInputError("sigma is a boolean", "pass a float σ or an integer index into the table's sigmas")
    return np.asarray(sigma).dtype.kind in "iu"


def _ratio_or_zero(num, den):
    """num/den where den > 0, else 0 (flat CDF pieces, repeated grid rows); numpy or torch."""
    if isinstance(den, torch.Tensor):
        return torch.where(den > 0, num / torch.where(den > 0, den, torch.ones_like(den)), torch.zeros_like(den))
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)


def _trapezoid_cdf(pdf: np.ndarray, omegas: np.ndarray) -> np.ndarray:
    steps = 0.5 * (pdf[:, 1:] + pdf[:, :-1]) * np.diff(omegas)
    return np.concatenate([np.zeros((pdf.shape[0], 1)), np.cumsum(steps, axis=1)], axis=1)


class IGSO3Table:
    """IGSO(3) pdf/cdf/score tables for ``sigmas`` (1-D, increasing, each ≥ 1e-3).

    Attributes (numpy float64): ``sigmas [S]``, ``omegas [W]``, ``pdf [S, W]`` (angle density),
    ``cdf [S, W]``, ``radial_score [S, W]`` (d/dω log f), ``score_norms [S]`` (E‖score‖²).
    """

    def __init__(self, sigmas, num_omega: int = 1000, l_max: int = igso3.DEFAULT_L_MAX):
        sigmas = igso3.check_sigma(sigmas)
        if sigmas.ndim != 1 or sigmas.size == 0:
            raise InvalidInputError(
                f"sigmas has shape {sigmas.shape}, expected a non-empty 1-D array", "pass e.g. np.geomspace(0.02, 1.5, 100)"
            )
        if np.any(np.diff(sigmas) <= 0) or sigmas[0] < MIN_TABLE_SIGMA:
            raise InvalidInputError(
                "sigmas must be strictly increasing and ≥ 1e-3", "sort them and drop duplicates and tiny values"
            )
        if int(num_omega) != num_omega or num_omega < 16:
            raise InvalidInputError(
                f"num_omega = {num_omega!r} is too small", "use an integer ≥ 16 (1000 is the default)"
            )
        self.l_max = igso3.check_l_max(l_max)
        self.sigmas = sigmas
        self.omegas = np.pi * np.linspace(0.0, 1.0, int(num_omega) + 1) ** 2
        log_f, self.radial_score = igso3.log_expansion_grid(self.omegas, sigmas, self.l_max)
        self.pdf = (1 - np.cos(self.omegas)) / np.pi * np.exp(log_f)
        cdf = _trapezoid_cdf(self.pdf, self.omegas)
        self.pdf_mass = cdf[:, -1]  # ≈ 1; its gap to 1 is the quadrature error
        self.cdf = cdf / self.pdf_mass[:, None]
        weighted = _trapezoid_cdf(self.radial_score**2 * self.pdf, self.omegas)[:, -1]
        self.score_norms = weighted / self.pdf_mass
        # All rows in one sorted array (row s shifted by 2s) so one searchsorted serves mixed rows.
        self._stacked_cdf = (self.cdf + 2.0 * np.arange(sigmas.size)[:, None]).ravel()
        self._torch_cache: dict = {}

    # -- σ lookup ---------------------------------------------------------------------------
    def _locate(self, sigma):
        """(σ values, lower row, upper row, weight of the upper row) for index or σ input."""
        if _is_index(sigma):
            idx = np.asarray(sigma)
            if np.any(idx < 0) or np.any(idx >= self.sigmas.size):
                raise _index_error(self.sigmas.size)
            return self.sigmas[idx], idx, idx, np.zeros(idx.shape)
        s = igso3.check_sigma(sigma)
        lo, hi = self.sigmas[0], self.sigmas[-1]
        tol = _RANGE_TOL * hi
        if np.any(s < lo - tol) or np.any(s > hi + tol):
            raise _range_error(lo, hi)
        s = np.clip(s, lo, hi)
        i1 = np.clip(np.searchsorted(self.sigmas, s, side="left"), 0, self.sigmas.size - 1)
        i0 = np.maximum(i1 - 1, 0)
        return s, i0, i1, _ratio_or_zero(s - self.sigmas[i0], self.sigmas[i1] - self.sigmas[i0])

    def sigma_index(self, sigma) -> np.ndarray:
        """Index of the grid σ nearest to each ``sigma`` value."""
        s = igso3.check_sigma(sigma)
        return np.argmin(np.abs(self.sigmas - s[..., None]), axis=-1)

    def _batch(self, sigma, n):
        """Per-sample (i0, i1, λ) arrays of length n; ``n=None`` takes it from an array ``sigma``."""
        _, i0, i1, lam = self._locate(sigma)
        if np.ndim(i0) == 0:
            if n is None:
                raise InvalidInputError("n is required when sigma is a single value", "pass n=number of samples")
            return (np.full(int(n), i0), np.full(int(n), i1), np.full(int(n), lam))
        if np.ndim(i0) != 1 or (n is not None and n != i0.size):
            raise _count_error(np.shape(i0), n)
        return i0, i1, lam

    # -- numpy --------------------------------------------------------------------------------
    def _inverse_cdf(self, u, rows):
        w = self.omegas.size
        j = np.searchsorted(self._stacked_cdf, u + 2.0 * rows, side="right") - 1
        j = np.clip(j - rows * w, 0, w - 2)
        c0, c1 = self.cdf[rows, j], self.cdf[rows, j + 1]
        t = np.clip(_ratio_or_zero(u - c0, c1 - c0), 0.0, 1.0)
        return self.omegas[j] + t * (self.omegas[j + 1] - self.omegas[j])

    def sample_angle(self, sigma, n: int | None, generator: np.random.Generator) -> np.ndarray:
        """Rotation angles ``[n]`` of IGSO(3)(σ) by inverse CDF."""
        _check_generator(generator)
        i0, i1, lam = self._batch(sigma, n)
        u = generator.random(i0.size)
        return (1 - lam) * self._inverse_cdf(u, i0) + lam * self._inverse_cdf(u, i1)

    def sample(self, sigma, n: int | None, generator: np.random.Generator) -> np.ndarray:
        """Rotation vectors ``[n, 3]`` of IGSO(3)(σ): inverse-CDF angle times a uniform axis."""
        omega = self.sample_angle(sigma, n, generator)
        axis = generator.standard_normal((omega.size, 3))
        norm = np.linalg.norm(axis, axis=-1, keepdims=True)
        axis = np.where(norm > 0, axis / np.where(norm > 0, norm, 1.0), [0.0, 0.0, 1.0])
        return axis * omega[:, None]

    def angle_cdf(self, omega, sigma_index: int) -> np.ndarray:
        """The tabulated CDF of row ``sigma_index`` at angles ``omega`` (what sampling inverts)."""
        return np.interp(omega, self.omegas, self.cdf[int(sigma_index)])

    def score(self, rotvec, sigma) -> np.ndarray:
        """Exact body-frame score at exp(rotvec) ``[..., 3]``; ``sigma`` broadcasts over rotvec[..., 0]."""
        return igso3.score(rotvec, self._locate(sigma)[0], self.l_max)

    def score_norm(self, sigma) -> np.ndarray:
        """E‖score‖² under IGSO(3)(σ) (≈ 3/σ² for small σ); divide a score loss by it to weight σ evenly."""
        s, i0, i1, _ = self._locate(sigma)
        ls = np.log(self.sigmas)
        mu = _ratio_or_zero(np.log(s) - ls[i0], ls[i1] - ls[i0])
        return np.exp((1 - mu) * np.log(self.score_norms[i0]) + mu * np.log(self.score_norms[i1]))

    def score_scaling(self, sigma) -> np.ndarray:
        """FrameDiff's loss scale: the RMS score component, sqrt(E‖score‖² / 3) (≈ 1/σ)."""
        return np.sqrt(self.score_norm(sigma) / 3)

    def perturb(self, r, sigma, generator: np.random.Generator):
        """(R · exp(v), v) with v ~ IGSO(3)(σ) per rotation; σ is one value or one per rotation."""
        r = as_float_array(r, "R")
        check_trailing(r.shape, (3, 3), "R")
        batch = r.shape[:-2]
        n = int(np.prod(batch, dtype=np.int64))
        sig = np.broadcast_to(np.asarray(sigma), batch).reshape(n) if np.ndim(sigma) else sigma
        v = self.sample(sig, n, generator).reshape(batch + (3,))
        return so3.retract_right(r, v), v.astype(r.dtype)

    # -- torch --------------------------------------------------------------------------------
    def _tensors(self, device):
        key = str(torch.device(device))
        if key not in self._torch_cache:
            f64 = dict(dtype=torch.float64, device=device)
            self._torch_cache[key] = {
                "sigmas": torch.as_tensor(self.sigmas, **f64),
                "omegas": torch.as_tensor(self.omegas, **f64),
                "cdf_flat": torch.as_tensor(self.cdf, **f64).reshape(-1),
                "stacked_cdf": torch.as_tensor(self._stacked_cdf, **f64),
                "log_norms": torch.as_tensor(np.log(self.score_norms), **f64),
            }
        return self._torch_cache[key]

    def _locate_torch(self, sigma, device):
        t = self._tensors(device)
        sig = _as_sigma_tensor(sigma, device)
        if _is_index(sig):
            idx = sig.long()
            if bool(((idx < 0) | (idx >= self.sigmas.size)).any()):
                raise _index_error(self.sigmas.size)
            return t["sigmas"][idx], idx, idx, torch.zeros(idx.shape, dtype=torch.float64, device=device)
        s = sig.to(torch.float64)
        lo, hi = self.sigmas[0], self.sigmas[-1]
        tol = _RANGE_TOL * hi
        if bool(((s < lo - tol) | (s > hi + tol) | ~torch.isfinite(s)).any()):
            raise _range_error(lo, hi)
        s = s.clamp(lo, hi)
        grid = t["sigmas"]
        i1 = torch.searchsorted(grid, s, right=False).clamp(0, self.sigmas.size - 1)
        i0 = (i1 - 1).clamp(min=0)
        return s, i0, i1, _ratio_or_zero(s - grid[i0], grid[i1] - grid[i0])

    def _inverse_cdf_torch(self, u, rows, t):
        w = self.omegas.size
        start = rows * w
        j = (torch.searchsorted(t["stacked_cdf"], u + 2.0 * rows, right=True) - 1 - start).clamp(0, w - 2)
        c0, c1 = t["cdf_flat"][start + j], t["cdf_flat"][start + j + 1]  # flat gathers: 5× faster than [rows, j]
        frac = _ratio_or_zero(u - c0, c1 - c0).clamp(0, 1)
        om = t["omegas"]
        return om[j] + frac * (om[j + 1] - om[j])

    def sample_torch(self, sigma, n: int | None = None, generator: torch.Generator | None = None,
                     dtype: torch.dtype = torch.float32, device=None) -> torch.Tensor:
        """Rotation vectors ``[n, 3]`` as a tensor; ``generator=None`` uses torch's global RNG."""
        if device is None:
            device = sigma.device if isinstance(sigma, torch.Tensor) else getattr(generator, "device", "cpu")
        t = self._tensors(device)
        _, i0, i1, lam = self._locate_torch(sigma, device)
        if i0.ndim == 0:
            if n is None:
                raise InvalidInputError("n is required when sigma is a single value", "pass n=number of samples")
            i0, i1, lam = i0.expand(int(n)), i1.expand(int(n)), lam.expand(int(n))
        elif i0.ndim != 1 or (n is not None and n != i0.numel()):
            raise _count_error(tuple(i0.shape), n)
        u = torch.rand(i0.numel(), generator=generator, dtype=torch.float64, device=device)
        omega = (1 - lam) * self._inverse_cdf_torch(u, i0, t) + lam * self._inverse_cdf_torch(u, i1, t)
        axis = torch.randn(i0.numel(), 3, generator=generator, dtype=torch.float64, device=device)
        axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(1e-300)
        return (axis * omega[:, None]).to(dtype)

    def score_torch(self, rotvec: torch.Tensor, sigma) -> torch.Tensor:
        """Exact body-frame score (tensor, rotvec's dtype and device)."""
        return igso3_torch.score(rotvec, self._locate_torch(sigma, rotvec.device)[0], self.l_max)

    def score_norm_torch(self, sigma, device=None) -> torch.Tensor:
        """``score_norm`` as a float64 tensor on ``device`` (default: sigma's device)."""
        if device is None:
            device = sigma.device if isinstance(sigma, torch.Tensor) else "cpu"
        t = self._tensors(device)
        s, i0, i1, _ = self._locate_torch(sigma, device)
        ls = torch.log(t["sigmas"])
        mu = _ratio_or_zero(torch.log(s) - ls[i0], ls[i1] - ls[i0])
        return torch.exp((1 - mu) * t["log_norms"][i0] + mu * t["log_norms"][i1])

    def perturb_torch(self, r: torch.Tensor, sigma, generator: torch.Generator | None = None):
        """(R · exp(v), v) as tensors; σ is one value or one per rotation (shape ``R.shape[:-2]``)."""
        check_trailing(tuple(r.shape), (3, 3), "R")
        batch = r.shape[:-2]
        n = int(np.prod(batch, dtype=np.int64))
        sig = _as_sigma_tensor(sigma, r.device)
        if sig.ndim:
            sig = sig.expand(batch).reshape(n)
        v = self.sample_torch(sig, n, generator, dtype=r.dtype, device=r.device).reshape(*batch, 3)
        return so3_torch.retract_right(r, v), v


def _check_generator(generator) -> None:
    if not isinstance(generator, np.random.Generator):
        raise InvalidInputError(
            f"generator is a {type(generator).__name__}, expected numpy.random.Generator",
            "pass np.random.default_rng(seed); for torch use the *_torch methods",
        )


def _as_sigma_tensor(sigma, device) -> torch.Tensor:
    # Through numpy so a Python float stays float64 (torch.as_tensor(0.3) would be float32).
    return sigma.to(device) if isinstance(sigma, torch.Tensor) else torch.as_tensor(np.asarray(sigma), device=device)


def _index_error(size: int) -> InvalidInputError:
    return InvalidInputError(f"sigma index out of range 0..{size - 1}", "pass an index into table.sigmas, or a float σ")


def _range_error(lo: float, hi: float) -> InvalidInputError:
    return InvalidInputError(
        f"sigma outside the table's range [{lo:g}, {hi:g}]",
        "build the IGSO3Table with sigmas that cover every σ you sample or score",
    )


def _count_error(shape, n) -> InvalidInputError:
    return InvalidInputError(f"sigma has shape {shape} but n = {n}", "pass one σ, or a 1-D array with one σ per sample")
