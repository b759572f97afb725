"""Samplers behind one scheduler interface (the diffusers pattern).

A scheduler owns the discretisation and the update rule; the denoiser never knows which one
runs it::

    scheduler.set_timesteps(T)                  # timesteps = [T, T-1, ..., 1]
    x = scheduler.init_sample(K, generator)     # (K, 4, 4) normalised TCP poses at s = 1
    for i in scheduler.timesteps:
        eps = model.denoise(x[None], scheduler.time(i), ctx)[0]
        out = scheduler.step(eps, i, x, generator)
        x = out.prev_sample                     # out.pred_original_sample: the denoiser's x̂₀ guess

Step ``i`` moves from s = i/T to s = (i-1)/T; the last step lands on the clean pose (s = 0,
sigma_R = 0). The prior is N(0, I) for the translation and Haar-uniform for the rotation,
which is what the forward process reaches at s = 1 (``schedule.py``).

Rotation updates are right multiplications R <- R exp(delta) with delta in so(3) built from
the predicted score ``score_hat = -kappa(sigma) eps_R`` (``diffusion.py``), so every iterate
stays on SO(3) by construction.

- ``DDPMScheduler`` (ancestral): translation by the DDPM posterior q(t_{i-1} | t_i, t_0_hat);
  rotation by a geodesic random walk with the variance-exploding posterior's mean and variance,
  ``delta = (s_i^2 - s_j^2) score_hat + sqrt((s_i^2 - s_j^2) s_j^2 / s_i^2) z``, z ~ N(0, I_3).
  ``temperature`` scales the injected noise (both parts; 1 = the exact reverse process).
  Below 1 it trades diversity for precision, as in low-temperature sampling of flows and
  diffusion policies: on 20 held-out objects (T = 25, K = 100, shipped weights, no filter)
  raw MuJoCo success went 29.1 % / 36.7 % / 44.6 % / 47.9 % at 1 / 0.7 / 0.5 / 0.3 while
  coverage of the verified grasps went 34.6 % / 36.8 % / 35.0 % / 29.6 %
  (benchmarks/results/generation.md): 0.5 is the default, the most precise setting that keeps
  the coverage of 1.
- ``DDIMScheduler`` (deterministic, eta = 0): translation by DDIM; rotation by one Euler step
  in sigma of the probability-flow ODE dR/dsigma = R hat(-sigma score), i.e.
  ``delta = (s_i - s_j) s_i score_hat``, the DDIM update of a variance-exploding process.
  With few steps it is the better choice: no noise is injected that later steps must remove.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation.diffusion import score_from_eps
from ovgrasp_studio.generation.schedule import NoiseSchedule, table_for
from ovgrasp_studio.generation.temperature import DEFAULT_TEMPERATURE, check_temperature
from ovgrasp_studio.lie.se3_torch import from_rt
from ovgrasp_studio.lie.so3_torch import random_rotations, retract_right

MAX_STEPS = 1000


@dataclass(frozen=True)
class SE3SchedulerOutput:
    """One step's result, as diffusers' ``DDPMSchedulerOutput``: the next sample and the clean
    pose the model's prediction stands for (x̂₀: t̂₀, and the rotation moved by sigma_R² times the
    predicted score, which is where the step to sigma = 0 lands). x̂₀ is what to look at when a
    trajectory goes wrong: it shows where the denoiser is heading before the noise clears."""

    prev_sample: torch.Tensor              # (..., 4, 4)
    pred_original_sample: torch.Tensor     # (..., 4, 4)


class SE3Scheduler:
    """Shared discretisation; subclasses define ``step``."""

    name = "base"

    def __init__(self, schedule: NoiseSchedule, clip_t: float = 3.0):
        self.schedule = schedule
        self.table = table_for(schedule.config)
        self.clip_t = clip_t          # |t_0_hat| bound, normalised units (30 cm at scale 0.1 m)
        self.num_steps = 0
        self.timesteps: list[int] = []

    def set_timesteps(self, num_steps: int) -> None:
        if int(num_steps) != num_steps or not 1 <= num_steps <= MAX_STEPS:
            raise InvalidInputError(f"num_steps = {num_steps!r} is not an integer in 1..{MAX_STEPS}",
                                    "use e.g. 25 (the paper's T) or 5-10 with the ddim sampler")
        self.num_steps = int(num_steps)
        self.timesteps = list(range(self.num_steps, 0, -1))

    def time(self, i: int) -> torch.Tensor:
        """Diffusion time s of step index i (0 = clean) as a 0-d float32 tensor."""
        if self.num_steps == 0:
            raise InvalidInputError("the scheduler has no timesteps", "call set_timesteps(num_steps) first")
        return torch.tensor(i / self.num_steps, dtype=torch.float32)

    def noise_levels(self, i: int) -> tuple[float, float]:
        """(sigma_t, sigma_R) at step index i; both 0 at i = 0."""
        if i == 0:
            return 0.0, 0.0
        s = self.time(i)
        return float(self.schedule.sigma_t(s)), float(self.schedule.sigma_r(s))

    def init_sample(self, num: int, generator: torch.Generator | None = None) -> torch.Tensor:
        t = torch.randn(num, 3, generator=generator)
        return from_rt(random_rotations(num, generator), t)

    def _levels(self, i: int):
        s, s_prev = self.time(i), self.time(i - 1)
        abar = self.schedule.alpha_bar(s)
        abar_prev = self.schedule.alpha_bar(s_prev) if i > 1 else torch.tensor(1.0)
        sig = self.schedule.sigma_r(s)
        sig_prev = self.schedule.sigma_r(s_prev) if i > 1 else torch.tensor(0.0)
        return abar, abar_prev, sig, sig_prev

    def _t0_hat(self, t, eps_t, abar):
        t0 = (t - (1 - abar).sqrt() * eps_t) / abar.sqrt()
        return t0.clamp(-self.clip_t, self.clip_t)

    def predicted_score(self, model_output: torch.Tensor, i: int) -> torch.Tensor:
        """Rotation score (K, 3) that model_output's eps_R stands for at step i."""
        return score_from_eps(self.table, model_output[..., 3:], self.schedule.sigma_r(self.time(i)))

    def pred_original(self, model_output: torch.Tensor, timestep: int, sample: torch.Tensor) -> torch.Tensor:
        """x̂₀ of ``sample`` at step ``timestep``: (clipped) t̂₀ and R exp(sigma_R² score_hat)."""
        abar, _, sig, _ = self._levels(timestep)
        t0 = self._t0_hat(sample[..., :3, 3], model_output[..., :3], abar)
        return from_rt(retract_right(sample[..., :3, :3], sig**2 * self.predicted_score(model_output, timestep)), t0)

    def step(self, model_output: torch.Tensor, timestep: int, sample: torch.Tensor,
             generator: torch.Generator | None = None) -> SE3SchedulerOutput:
        return SE3SchedulerOutput(self._step(model_output, timestep, sample, generator),
                                  self.pred_original(model_output, timestep, sample))

    def _step(self, model_output, timestep, sample, generator) -> torch.Tensor:
        raise NotImplementedError


class DDPMScheduler(SE3Scheduler):
    name = "ddpm"

    def __init__(self, schedule: NoiseSchedule, clip_t: float = 3.0, temperature: float = DEFAULT_TEMPERATURE):
        super().__init__(schedule, clip_t)
        self.temperature = check_temperature(temperature)

    def _step(self, model_output, timestep, sample, generator=None):
        abar, abar_prev, sig, sig_prev = self._levels(timestep)
        t, rot = sample[..., :3, 3], sample[..., :3, :3]
        eps_t = model_output[..., :3]
        # Translation: DDPM posterior mean and variance around the (clipped) t_0 estimate.
        t0 = self._t0_hat(t, eps_t, abar)
        alpha = abar / abar_prev
        beta = 1 - alpha
        mean = (abar_prev.sqrt() * beta * t0 + alpha.sqrt() * (1 - abar_prev) * t) / (1 - abar)
        var = beta * (1 - abar_prev) / (1 - abar)
        # Rotation: geodesic random walk with the VE posterior's drift and variance.
        dvar = sig**2 - sig_prev**2
        drift = dvar * self.predicted_score(model_output, timestep)
        if timestep > 1:
            mean = mean + self.temperature * var.sqrt() * torch.randn(t.shape, generator=generator, dtype=t.dtype)
            z = torch.randn(drift.shape, generator=generator, dtype=drift.dtype)
            drift = drift + self.temperature * (dvar * sig_prev**2 / sig**2).sqrt() * z
        return from_rt(retract_right(rot, drift), mean)


class DDIMScheduler(SE3Scheduler):
    name = "ddim"

    def _step(self, model_output, timestep, sample, generator=None):
        abar, abar_prev, sig, sig_prev = self._levels(timestep)
        t, rot = sample[..., :3, 3], sample[..., :3, :3]
        t0 = self._t0_hat(t, model_output[..., :3], abar)
        eps_t = (t - abar.sqrt() * t0) / (1 - abar).sqrt()     # consistent with the clipped t0
        t_prev = abar_prev.sqrt() * t0 + (1 - abar_prev).sqrt() * eps_t
        delta = (sig - sig_prev) * sig * self.predicted_score(model_output, timestep)
        return from_rt(retract_right(rot, delta), t_prev)


SCHEDULERS: dict[str, type[SE3Scheduler]] = {"ddpm": DDPMScheduler, "ddim": DDIMScheduler}


def make_scheduler(name: str, schedule: NoiseSchedule, temperature: float = DEFAULT_TEMPERATURE) -> SE3Scheduler:
    """``temperature`` applies to the ancestral sampler; DDIM injects no noise, so it has none."""
    try:
        cls = SCHEDULERS[name]
    except KeyError:
        raise InvalidInputError(f"unknown sampler {name!r}", f"use one of {', '.join(SCHEDULERS)}") from None
    if cls is DDPMScheduler:
        return cls(schedule, temperature=temperature)
    check_temperature(temperature)
    return cls(schedule)
