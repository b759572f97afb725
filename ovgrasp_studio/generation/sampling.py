"""sample_grasps: K grasp candidates from one observed cloud, with the whole denoising trajectory.

Pipeline: validate the cloud -> normalised frame (centroid, fixed scale) -> resample to the
model's point count -> encode once -> T scheduler steps over all K candidates at once ->
back to world hand poses -> optional collision-aware filter (hand boxes vs observed points).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation.clouds import resample_cloud, validate_cloud
from ovgrasp_studio.generation.frames import NormalisedFrame
from ovgrasp_studio.generation.model import GraspDiffusionModel
from ovgrasp_studio.generation.schedulers import DEFAULT_TEMPERATURE, make_scheduler
from ovgrasp_studio.gripper import MAX_WIDTH, lowest_z, points_in_hand

MAX_CANDIDATES = 10_000


@dataclass(frozen=True)
class SampleResult:
    """Candidates and their history; every pose is a (4, 4) float32 world-frame hand pose.

    ``trajectory[0]`` is the prior sample, ``trajectory[k]`` the poses after k steps and
    ``trajectory[-1] == poses``. ``pred_original`` (T, K, 4, 4) is the denoiser's guess x̂₀ of the
    clean pose made at each step from ``trajectory[k]`` (schedulers.SE3SchedulerOutput). ``sigma_t``/``sigma_r`` are the noise levels of each
    trajectory entry (T+1,), ending at 0. ``eps_t_norm``/``eps_r_norm``/``score_r_norm``
    (T, K) are the norms of the prediction made at each step (the one that produced
    trajectory[k+1]). ``penetration`` (K,) counts observed points inside the hand and
    ``kept`` (K,) is False for candidates the collision filter dropped (all True when off).
    """

    poses: np.ndarray
    trajectory: np.ndarray
    pred_original: np.ndarray
    sigma_t: np.ndarray
    sigma_r: np.ndarray
    eps_t_norm: np.ndarray
    eps_r_norm: np.ndarray
    score_r_norm: np.ndarray
    kept: np.ndarray
    penetration: np.ndarray
    sampler: str
    temperature: float
    num_steps: int
    seed: int
    frame_centre: np.ndarray
    frame_scale: float
    frame_rotation: np.ndarray
    timings_s: dict = field(default_factory=dict)

    @property
    def dropped(self) -> np.ndarray:
        """Indices of the candidates the collision filter dropped."""
        return np.flatnonzero(~self.kept)

    def filtered(self) -> "SampleResult":
        """The same result restricted to the kept candidates (trajectory and norms too)."""
        k = self.kept
        return replace(self, poses=self.poses[k], trajectory=self.trajectory[:, k],
                       pred_original=self.pred_original[:, k], eps_t_norm=self.eps_t_norm[:, k],
                       eps_r_norm=self.eps_r_norm[:, k], score_r_norm=self.score_r_norm[:, k],
                       kept=self.kept[k], penetration=self.penetration[k])


def _check_int(name: str, value, lo: int, hi: int, hint: str) -> int:
    try:
        ok = not isinstance(value, bool) and int(value) == value and lo <= value <= hi
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InvalidInputError(f"{name} = {value!r} is not an integer in {lo}..{hi}", hint)
    return int(value)


@torch.inference_mode()
def sample_grasps(model: GraspDiffusionModel, cloud, *, num_candidates: int = 100, num_steps: int = 25,
                  sampler: str = "ddpm", temperature: float = DEFAULT_TEMPERATURE, seed: int = 0,
                  collision_filter: bool = False,
                  filter_margin: float = 0.0, max_penetrating_points: int = 0,
                  gripper_width: float = MAX_WIDTH, table_z: float | None = None, progress=None) -> SampleResult:
    """K = num_candidates grasps for the world cloud (N, 3) after T = num_steps denoising steps.

    ``sampler`` is "ddpm" (ancestral, its injected noise scaled by ``temperature``; see
    schedulers.py) or "ddim" (deterministic). Same seed and inputs give the
    same result. With ``collision_filter`` a candidate is dropped when more than
    ``max_penetrating_points`` observed points lie inside the open hand's boxes grown by
    ``filter_margin`` metres, and, with ``table_z`` (the world height of the surface the object
    stands on, when it is known), when the open hand reaches below it. ``progress``: a bar
    ticked once per denoising step (progress.bar / a stage's ctx.bar).
    """
    clock = time.perf_counter()
    k = _check_int("num_candidates", num_candidates, 1, MAX_CANDIDATES, "ask for 1 to 10000 candidates (default 100)")
    if any(p.device.type != "cpu" for p in model.parameters()):
        raise InvalidInputError("sample_grasps runs on the CPU but the model is on another device",
                                "move it first with model.cpu()")
    seed = _check_int("seed", seed, 0, 2**63 - 1, "pass a non-negative integer seed")
    scheduler = make_scheduler(sampler, model.schedule, temperature)
    scheduler.set_timesteps(num_steps)
    cloud_w = validate_cloud(cloud)
    cfg = model.config
    frame = NormalisedFrame.from_cloud(cloud_w, cfg.scale_m, cfg.canonical_yaw)
    rng = np.random.default_rng(seed)
    generator = torch.Generator().manual_seed(int(seed))
    cloud_n = torch.from_numpy(frame.points_to_normalised(resample_cloud(cloud_w, cfg.num_points, rng)))

    model.eval()
    ctx = model.encode(cloud_n[None])
    t_encoded = time.perf_counter()

    x = scheduler.init_sample(k, generator)
    steps, guesses = [x], []
    norms = np.zeros((3, scheduler.num_steps, k), np.float32)
    for n, i in enumerate(scheduler.timesteps):
        eps = model.denoise(x[None], scheduler.time(i), ctx)[0]
        norms[0, n] = eps[:, :3].norm(dim=-1).numpy()
        norms[1, n] = eps[:, 3:].norm(dim=-1).numpy()
        norms[2, n] = scheduler.predicted_score(eps, i).norm(dim=-1).numpy()
        out = scheduler.step(eps, i, x, generator)
        x = out.prev_sample
        steps.append(x)
        guesses.append(out.pred_original_sample)
        if progress is not None:
            progress.update(1)
    t_denoised = time.perf_counter()

    trajectory = frame.poses_to_world(torch.stack(steps)).numpy().astype(np.float32)
    pred_original = frame.poses_to_world(torch.stack(guesses)).numpy().astype(np.float32)
    poses = trajectory[-1]
    penetration = np.zeros(k, np.int64)
    kept = np.ones(k, bool)
    if collision_filter:
        # torch tensors take gripper.py's bmm path, ~6x faster than its numpy einsum
        counts = points_in_hand(torch.from_numpy(poses), torch.from_numpy(cloud_w), width=gripper_width,
                                margin=filter_margin)
        penetration = counts.numpy().astype(np.int64)
        kept = penetration <= max_penetrating_points
        if table_z is not None:
            # The table is rarely in the cloud (it is cropped away), but a hand through it is
            # as unexecutable as one through the object: on held-out objects this check moved
            # the top-1 by Q_geo from 74 % to 94 % success (benchmarks/results/generation.md).
            kept &= lowest_z(poses, gripper_width) >= float(table_z)
    levels = np.array([scheduler.noise_levels(i) for i in range(scheduler.num_steps, -1, -1)], np.float32)
    done = time.perf_counter()
    return SampleResult(
        poses=poses, trajectory=trajectory, pred_original=pred_original, sigma_t=levels[:, 0], sigma_r=levels[:, 1],
        eps_t_norm=norms[0], eps_r_norm=norms[1], score_r_norm=norms[2], kept=kept, penetration=penetration,
        sampler=sampler, temperature=float(temperature), num_steps=scheduler.num_steps, seed=int(seed),
        frame_centre=frame.centre.astype(np.float32), frame_scale=frame.scale,
        frame_rotation=frame.rotation.astype(np.float32),
        timings_s={"encode": t_encoded - clock, "denoise": t_denoised - t_encoded, "filter": done - t_denoised,
                   "total": done - clock},
    )
