"""Noise levels as functions of a continuous diffusion time s in [0, 1] (0 clean, 1 pure noise).

Training draws s uniformly, so any number of sampling steps T can be used afterwards: step
``i`` of ``T`` runs at ``s = i / T``. Translation and rotation share s.

- Translation, variance preserving (DDPM): ``t_s = sqrt(abar(s)) t_0 + sqrt(1 - abar(s)) eps``
  with the cosine schedule of Nichol & Dhariwal (2021), ``abar`` clamped to
  [``abar_min``, 1] so that s = 1 is N(0, I) up to a 1 % trace of the data and DDIM's
  ``t_0`` estimate never divides by zero.
- Rotation, variance exploding on SO(3): ``R_s = R_0 exp(v)``, ``v ~ IGSO(3)(sigma_R(s))``
  with ``sigma_R`` log-linear from ``sigma_r_min`` to ``sigma_r_max`` (FrameDiff's shape).
  The maximum is 2.0 rather than FrameDiff's 1.5: the total-variation distance of
  IGSO(3)(sigma) from the Haar (uniform) distribution is 13 % at 1.5 but 2.3 % at 2.0, so
  sampling can start from uniform rotations without a prior mismatch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.lie import IGSO3Table

IGSO3_LEVELS = 256   # sigma grid of the IGSO(3) table; sampling interpolates between levels


@dataclass(frozen=True)
class ScheduleConfig:
    abar_min: float = 1e-4          # translation signal left at s = 1 (sqrt: 1 %)
    cosine_offset: float = 0.008    # Nichol & Dhariwal's s offset
    sigma_r_min: float = 0.02       # rad, rotation noise at s = 0
    sigma_r_max: float = 2.0        # rad, rotation noise at s = 1 (~uniform)

    def __post_init__(self):
        if not (0 < self.abar_min < 1 and 0 < self.sigma_r_min < self.sigma_r_max):
            raise InvalidInputError(f"invalid noise schedule {self}",
                                    "need 0 < abar_min < 1 and 0 < sigma_r_min < sigma_r_max")


@lru_cache(maxsize=8)
def igso3_table(sigma_min: float, sigma_max: float) -> IGSO3Table:
    """One table per schedule (~0.2 s to build), shared by training and every sampler."""
    return IGSO3Table(np.geomspace(sigma_min, sigma_max, IGSO3_LEVELS))


def table_for(config: ScheduleConfig) -> IGSO3Table:
    return igso3_table(config.sigma_r_min, config.sigma_r_max)


def score_scale(table: IGSO3Table, sigma_r: torch.Tensor) -> torch.Tensor:
    """kappa(sigma) = sqrt(E|score|^2 / 3), the RMS score component (~1/sigma for small sigma)."""
    return (table.score_norm_torch(sigma_r) / 3).sqrt().to(sigma_r.dtype)


class NoiseSchedule:
    """abar(s), sigma_t(s) = sqrt(1 - abar(s)) and sigma_R(s), vectorised over torch tensors."""

    def __init__(self, config: ScheduleConfig = ScheduleConfig()):
        self.config = config
        c = config.cosine_offset
        self._cos0 = math.cos(c / (1 + c) * math.pi / 2) ** 2

    def alpha_bar(self, s: torch.Tensor) -> torch.Tensor:
        c = self.config.cosine_offset
        abar = torch.cos((s + c) / (1 + c) * math.pi / 2).square() / self._cos0
        return abar.clamp(self.config.abar_min, 1.0)

    def sigma_t(self, s: torch.Tensor) -> torch.Tensor:
        """Standard deviation of the translation noise component."""
        return (1 - self.alpha_bar(s)).clamp_min(0).sqrt()

    def sigma_r(self, s: torch.Tensor) -> torch.Tensor:
        lo, hi = math.log(self.config.sigma_r_min), math.log(self.config.sigma_r_max)
        return torch.exp(lo + s * (hi - lo))

    @property
    def table(self) -> IGSO3Table:
        return table_for(self.config)

    def rotation_output_scale(self, s: torch.Tensor) -> torch.Tensor:
        """c_out(s) = max(kappa(sigma_R(s)), 1): eps_R_hat = c_out * network output.

        Preconditioning in the spirit of EDM (Karras et al. 2022): for small sigma the target
        eps_R ~ log(R_0^T R_s) / sigma changes by O(1) when R_s moves by O(sigma), a gain of
        1/sigma = 50 that a network reading R's entries learns only very slowly (in a toy run it
        never learned the grasp yaw). Scaled by c_out ~ 1/sigma, the network outputs the
        rotation offset itself (radians), with unit gain; above sigma ~ 1 it outputs eps_R.
        """
        return score_scale(self.table, self.sigma_r(s)).clamp_min(1.0)
