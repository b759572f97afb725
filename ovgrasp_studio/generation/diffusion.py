"""The forward process q(G_s | G_0) on SE(3) and the training loss of the paper's Eq. (1).

Translation (normalised TCP position): ``t_s = sqrt(abar) t_0 + sqrt(1 - abar) eps_t``,
``eps_t ~ N(0, I)``: the standard DDPM target.

Rotation: ``R_s = R_0 exp(v)``, ``v ~ IGSO(3)(sigma_R(s))`` drawn in the Lie algebra (inverse-CDF
angle, uniform axis) and mapped to the group with exp, so R_s is always a rotation. The noise
target is the conditional score rescaled to unit variance (FrameDiff's score scaling):

    eps_R = -grad log p(R_s | R_0) / kappa(sigma),   kappa(sigma) = sqrt(E|score|^2 / 3),

with the score taken in the body frame at R_s (``IGSO3Table.score_torch`` at v). Why this is a
proper noise-prediction target on SO(3):
- small sigma: IGSO(3) tends to exp(N(0, sigma^2 I)), the score to -v / sigma^2 and kappa to
  1 / sigma, so eps_R -> log(R_0^T R_s) / sigma: exactly the Gaussian noise that was added,
  the Euclidean eps of DDPM;
- any sigma: eps_R is a fixed (sigma-only) rescaling of the conditional score, so its
  regression optimum E[eps_R | R_s] is -(marginal score) / kappa (denoising score matching,
  Vincent 2011) - the quantity both samplers need - and E|eps_R|^2 = 3 at every noise level,
  so L_t and L_R weigh every sigma alike. (log(R_0^T R_s) / sigma would not have this property
  once the noise wraps around pi.)
The samplers turn the prediction back into a score with ``score_from_eps``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation.model import GraspDiffusionModel
from ovgrasp_studio.generation.schedule import NoiseSchedule, score_scale, table_for
from ovgrasp_studio.lie import IGSO3Table
from ovgrasp_studio.lie.se3_torch import from_rt
from ovgrasp_studio.lie.so3_torch import retract_right

def eps_from_score(table: IGSO3Table, score: torch.Tensor, sigma_r: torch.Tensor) -> torch.Tensor:
    return -score / score_scale(table, sigma_r)[..., None]


def score_from_eps(table: IGSO3Table, eps_r: torch.Tensor, sigma_r: torch.Tensor) -> torch.Tensor:
    return -eps_r * score_scale(table, sigma_r)[..., None]


@dataclass
class NoisedPoses:
    poses: torch.Tensor    # (..., 4, 4) G_s: noisy normalised TCP poses
    eps_t: torch.Tensor    # (..., 3) translation noise (the target)
    eps_r: torch.Tensor    # (..., 3) rotation target, the unit-variance score above
    rotvec: torch.Tensor   # (..., 3) v with R_s = R_0 exp(v)
    sigma_t: torch.Tensor  # (...)
    sigma_r: torch.Tensor  # (...)


def add_noise(poses0: torch.Tensor, s: torch.Tensor, schedule: NoiseSchedule,
              generator: torch.Generator | None = None) -> NoisedPoses:
    """Draw G_s ~ q(G_s | G_0) for clean normalised TCP poses (..., 4, 4) at times s (...)."""
    table = table_for(schedule.config)
    batch = poses0.shape[:-2]
    s = s.expand(batch).to(poses0.dtype)
    rot0, t0 = poses0[..., :3, :3], poses0[..., :3, 3]
    abar = schedule.alpha_bar(s)
    # Noise is drawn where the generator lives (CPU by default) and moved to the poses' device.
    noise_device = generator.device if generator is not None else poses0.device
    eps_t = torch.randn(t0.shape, generator=generator, dtype=t0.dtype, device=noise_device).to(poses0.device)
    t_s = abar.sqrt()[..., None] * t0 + (1 - abar).sqrt()[..., None] * eps_t
    sigma_r = schedule.sigma_r(s)
    flat_sigma = sigma_r.reshape(-1)
    v = table.sample_torch(flat_sigma.to(noise_device), flat_sigma.numel(), generator, dtype=poses0.dtype,
                           device=noise_device).reshape(*batch, 3).to(poses0.device)
    score = table.score_torch(v, sigma_r)
    return NoisedPoses(poses=from_rt(retract_right(rot0, v), t_s), eps_t=eps_t,
                       eps_r=eps_from_score(table, score, sigma_r), rotvec=v,
                       sigma_t=(1 - abar).sqrt(), sigma_r=sigma_r)


ROTATION_WEIGHTINGS = ("eps", "output")


def diffusion_loss(model: GraspDiffusionModel, cloud_norm: torch.Tensor, poses0: torch.Tensor,
                   generator: torch.Generator | None = None, s: torch.Tensor | None = None,
                   rotation_weighting: str = "eps"):
    """Eq. (1): E |eps - eps_theta(G_s, s, c)|^2 = L_t + L_R, averaged over B clouds x K poses.

    cloud_norm (B, N, 3); poses0 (B, K, 4, 4) clean normalised TCP poses (K noise draws per
    cloud share one encoding); s (B, K) or drawn uniformly. ``rotation_weighting`` "eps" is
    Eq. (1) as written; "output" divides each rotation term by c_out(sigma)^2, i.e. measures
    it in the network's output units (EDM's loss weight). Returns (loss, {"loss_t", "loss_r"}),
    the parts always unweighted so runs stay comparable.
    """
    if rotation_weighting not in ROTATION_WEIGHTINGS:
        raise InvalidInputError(f"unknown rotation_weighting {rotation_weighting!r}", f"use one of {ROTATION_WEIGHTINGS}")
    if s is None:
        device = generator.device if generator is not None else poses0.device
        s = torch.rand(poses0.shape[:2], generator=generator, dtype=poses0.dtype, device=device).to(poses0.device)
    noised = add_noise(poses0, s, model.schedule, generator)
    pred = model(cloud_norm, noised.poses, s)
    err_t = (pred[..., :3] - noised.eps_t).square().sum(-1)
    err_r = (pred[..., 3:] - noised.eps_r).square().sum(-1)
    weight_r = 1.0
    if rotation_weighting == "output" and model.config.denoiser.precondition_rotation:
        weight_r = model.schedule.rotation_output_scale(s.expand(err_r.shape)).square().reciprocal()
    loss = err_t.mean() + (weight_r * err_r).mean()
    return loss, {"loss_t": err_t.mean().detach(), "loss_r": err_r.mean().detach()}
