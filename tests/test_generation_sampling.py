"""Samplers behind one scheduler interface, and sample_grasps end to end."""

import numpy as np
import pytest
import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation.diffusion import eps_from_score
from ovgrasp_studio.generation.schedule import table_for
from ovgrasp_studio.generation.model import GraspDiffusionModel, tiny_generator_config
from ovgrasp_studio.generation.sampling import sample_grasps
from ovgrasp_studio.generation.schedule import NoiseSchedule
from ovgrasp_studio.generation.schedulers import DDIMScheduler, DDPMScheduler, make_scheduler
from ovgrasp_studio.gripper import points_in_hand
from ovgrasp_studio.lie import igso3_torch
from ovgrasp_studio.lie.so3_torch import log, random_rotations, rotation_angle


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    return GraspDiffusionModel(tiny_generator_config()).eval()


def box_cloud(n=600, seed=0, offset=(0.5, 0.1, 0.0)):
    """Points on the faces of a 6 x 4 x 10 cm box standing on z = 0."""
    rng = np.random.default_rng(seed)
    half = np.array([0.03, 0.02, 0.05])
    p = rng.uniform(-1, 1, (n, 3))
    axis = rng.integers(0, 3, n)
    p[np.arange(n), axis] = np.sign(p[np.arange(n), axis])
    return (p * half + [0, 0, 0.05] + np.asarray(offset)).astype(np.float32)


# ---------------------------------------------------------------- scheduler math, exact scores

class MixtureOracle:
    """The exact eps of a data distribution with two SE(3) atoms (what a perfect denoiser outputs)."""

    def __init__(self, schedule):
        g = torch.Generator().manual_seed(0)
        self.rot = random_rotations(2, g)
        self.t = torch.tensor([[1.0, 0.0, 0.5], [-1.0, 0.2, 0.5]])
        self.schedule, self.table = schedule, table_for(schedule.config)

    def __call__(self, x, s):
        abar, sig = self.schedule.alpha_bar(s), self.schedule.sigma_r(s)
        logw, eps_t, score = [], [], []
        for j in range(2):
            e = (x[:, :3, 3] - abar.sqrt() * self.t[j]) / (1 - abar).sqrt()
            v = log(self.rot[j].T @ x[:, :3, :3])
            log_f, _ = igso3_torch.log_expansion_and_dlog(v.norm(dim=-1).double(), sig.double())
            logw.append(-0.5 * e.square().sum(-1) + log_f.float())
            eps_t.append(e)
            score.append(self.table.score_torch(v, sig.expand(len(x))))
        w = torch.softmax(torch.stack(logw, -1), -1)[..., None]
        eps_t = (w * torch.stack(eps_t, 1)).sum(1)
        score = (w * torch.stack(score, 1)).sum(1)
        return torch.cat([eps_t, eps_from_score(self.table, score, sig.expand(len(x)))], -1)


@pytest.mark.parametrize("name", ["ddpm", "ddim"])
@pytest.mark.parametrize("steps", [5, 25])
def test_schedulers_with_exact_scores_land_on_both_modes(name, steps):
    schedule = NoiseSchedule()
    oracle = MixtureOracle(schedule)
    scheduler = make_scheduler(name, schedule, temperature=1.0)    # the exact reverse process
    scheduler.set_timesteps(steps)
    assert scheduler.timesteps == list(range(steps, 0, -1))
    gen = torch.Generator().manual_seed(1)
    x = scheduler.init_sample(300, gen)
    for i in scheduler.timesteps:
        x = scheduler.step(oracle(x, scheduler.time(i)), i, x, gen).prev_sample
    err_t = torch.stack([(x[:, :3, 3] - oracle.t[j]).norm(dim=-1) for j in range(2)], -1)
    mode = err_t.argmin(-1)
    err_r = torch.stack([rotation_angle(oracle.rot[j].T @ x[:, :3, :3]) for j in range(2)], -1)
    assert float(err_t.min(-1).values.max()) < 1e-4
    assert float(err_r.gather(1, mode[:, None]).max()) < 1e-3   # rotation of the same atom as t
    assert 0.35 < float((mode == 0).float().mean()) < 0.65       # no mode collapse


def test_ddpm_temperature_scales_only_the_injected_noise():
    """Same state, same model output, same random draws: the step's offset from the noise-free
    update (temperature 0) grows linearly with the temperature, in t and in so(3)."""
    schedule = NoiseSchedule()
    oracle = MixtureOracle(schedule)
    x = make_scheduler("ddim", schedule).init_sample(64, torch.Generator().manual_seed(3))
    steps = {}
    for temp in (0.0, 0.5, 1.0):
        sched = make_scheduler("ddpm", schedule, temperature=temp)
        sched.set_timesteps(10)
        eps = oracle(x, sched.time(7))
        steps[temp] = sched.step(eps, 7, x, torch.Generator().manual_seed(4)).prev_sample
    def offset(temp):
        d_t = steps[temp][:, :3, 3] - steps[0.0][:, :3, 3]
        return d_t, log(steps[0.0][:, :3, :3].transpose(1, 2) @ steps[temp][:, :3, :3])
    (t_half, r_half), (t_one, r_one) = offset(0.5), offset(1.0)
    assert float(t_one.norm(dim=-1).mean()) > 0.05
    torch.testing.assert_close(2 * t_half, t_one, atol=1e-5, rtol=1e-4)
    # rotations: exp(a + b) != exp(a) exp(b), so compare angles loosely
    ratio = r_one.norm(dim=-1) / r_half.norm(dim=-1).clamp_min(1e-9)
    assert 1.8 < float(ratio.median()) < 2.2
    # the last step lands on the estimate whatever the temperature
    last = [make_scheduler("ddpm", schedule, temperature=temp) for temp in (0.2, 1.0)]
    for sched in last:
        sched.set_timesteps(10)
    outs = [sched.step(oracle(x, sched.time(1)), 1, x, torch.Generator().manual_seed(5)) for sched in last]
    torch.testing.assert_close(outs[0], outs[1])


def test_temperature_is_checked_and_old_records_read_as_exact_sampling():
    from ovgrasp_studio.bench.suite import BenchConfig
    from ovgrasp_studio.generation.schedulers import DEFAULT_TEMPERATURE
    from support.configs import schema1_bench
    from ovgrasp_studio.pipeline.params import PipelineParams

    for bad in (-0.1, 2.5, "hot", True):
        with pytest.raises(InvalidInputError, match="temperature"):
            make_scheduler("ddpm", NoiseSchedule(), temperature=bad)
        with pytest.raises(InvalidInputError, match="temperature"):
            PipelineParams(temperature=bad)
    assert PipelineParams().temperature == BenchConfig().pipeline.temperature == DEFAULT_TEMPERATURE
    old = PipelineParams().to_dict()
    del old["temperature"]
    assert PipelineParams.from_dict(old, version=1).temperature == 1.0      # schema 1: before temperature
    assert PipelineParams.from_dict(old).temperature == DEFAULT_TEMPERATURE  # today's schema: today's default
    assert PipelineParams.from_dict(PipelineParams(temperature=0.3).to_dict()).temperature == 0.3
    old_bench = schema1_bench()
    del old_bench["temperature"]
    assert BenchConfig.from_dict(old_bench, version=1).pipeline.temperature == 1.0


def test_scheduler_rejects_bad_step_counts_and_names():
    sched = DDPMScheduler(NoiseSchedule())
    for bad in (0, -3, 2.5, 10_000):
        with pytest.raises(InvalidInputError):
            sched.set_timesteps(bad)
    with pytest.raises(InvalidInputError):
        DDIMScheduler(NoiseSchedule()).time(1)   # before set_timesteps
    with pytest.raises(InvalidInputError, match="unknown sampler"):
        make_scheduler("euler", NoiseSchedule())


# ---------------------------------------------------------------- sample_grasps

@pytest.mark.parametrize("sampler", ["ddpm", "ddim"])
def test_sample_grasps_shapes_trajectory_and_so3(model, sampler):
    cloud = box_cloud()
    res = sample_grasps(model, cloud, num_candidates=12, num_steps=6, sampler=sampler, seed=3)
    assert res.poses.shape == (12, 4, 4) and res.poses.dtype == np.float32
    assert res.trajectory.shape == (7, 12, 4, 4) and res.trajectory.dtype == np.float32
    assert np.array_equal(res.trajectory[-1], res.poses)
    assert res.sigma_t.shape == res.sigma_r.shape == (7,)
    assert res.sigma_t[-1] == 0 and res.sigma_r[-1] == 0
    assert np.all(np.diff(res.sigma_t) < 0) and np.all(np.diff(res.sigma_r) < 0)
    assert res.sigma_r[0] == pytest.approx(2.0)
    for norms in (res.eps_t_norm, res.eps_r_norm, res.score_r_norm):
        assert norms.shape == (6, 12) and np.isfinite(norms).all()
    assert res.kept.all() and res.dropped.size == 0
    rot = res.trajectory[..., :3, :3].astype(np.float64)
    assert np.abs(np.swapaxes(rot, -1, -2) @ rot - np.eye(3)).max() < 1e-4
    assert np.abs(np.linalg.det(rot) - 1).max() < 1e-4
    assert np.all(res.trajectory[..., 3, :] == [0, 0, 0, 1])


def test_sample_grasps_is_seeded_and_works_in_the_world_frame(model):
    cloud = box_cloud()
    a = sample_grasps(model, cloud, num_candidates=8, num_steps=4, seed=7)
    b = sample_grasps(model, cloud, num_candidates=8, num_steps=4, seed=7)
    c = sample_grasps(model, cloud, num_candidates=8, num_steps=4, seed=8)
    assert np.array_equal(a.trajectory, b.trajectory)
    assert not np.allclose(a.poses, c.poses)
    # The normalised frame is object-centred: moving the cloud moves every grasp with it.
    shift = np.array([-0.3, 0.25, 0.1], np.float32)
    moved = sample_grasps(model, cloud + shift, num_candidates=8, num_steps=4, seed=7)
    assert np.allclose(moved.poses[:, :3, :3], a.poses[:, :3, :3], atol=1e-4)
    assert np.allclose(moved.poses[:, :3, 3], a.poses[:, :3, 3] + shift, atol=1e-4)
    assert np.allclose(moved.frame_centre, cloud.mean(0) + shift, atol=1e-5)


def test_collision_filter_drops_exactly_the_penetrating_candidates(model):
    # A 40 cm block of points: hands of an untrained model's candidates cut it to varying depths.
    cloud = np.random.default_rng(0).uniform(-0.2, 0.2, (3000, 3)).astype(np.float32)
    res = sample_grasps(model, cloud, num_candidates=64, num_steps=3, seed=0, collision_filter=True)
    expected = points_in_hand(res.poses, cloud)
    assert np.array_equal(res.penetration, expected)
    assert np.array_equal(res.kept, expected == 0)
    limit = int(np.median(expected))
    assert expected.max() > limit
    res = sample_grasps(model, cloud, num_candidates=64, num_steps=3, seed=0, collision_filter=True,
                        max_penetrating_points=limit)
    assert np.array_equal(res.kept, expected <= limit) and 0 < res.dropped.size < 64
    assert np.array_equal(res.dropped, np.flatnonzero(expected > limit))
    kept = res.filtered()
    assert kept.poses.shape[0] == int(res.kept.sum())
    assert kept.trajectory.shape == (4, kept.poses.shape[0], 4, 4)
    assert np.array_equal(kept.trajectory[-1], kept.poses) and kept.kept.all()
    assert np.array_equal(kept.poses, res.poses[res.kept])


@pytest.mark.parametrize("cloud, match", [
    (np.zeros((0, 3)), "empty"),
    (np.full((500, 3), np.nan), "NaN"),
    (box_cloud(n=10), "only 10 points"),
    (np.zeros((500, 2)), "shape"),
    (np.ones((500, 3)), "spans only"),
    ("not a cloud", "numeric|shape"),
])
def test_bad_clouds_are_rejected(model, cloud, match):
    with pytest.raises(InvalidInputError, match=match) as err:
        sample_grasps(model, cloud, num_candidates=2, num_steps=2)
    assert err.value.hint


def test_bad_sampling_arguments_are_rejected(model):
    cloud = box_cloud()
    with pytest.raises(InvalidInputError):
        sample_grasps(model, cloud, num_candidates=0)
    with pytest.raises(InvalidInputError):
        sample_grasps(model, cloud, num_steps=0)
    with pytest.raises(InvalidInputError, match="unknown sampler"):
        sample_grasps(model, cloud, sampler="dpm")
    for bad in ("many", None, 2.5):
        with pytest.raises(InvalidInputError):
            sample_grasps(model, cloud, num_candidates=bad)
    with pytest.raises(InvalidInputError):
        sample_grasps(model, cloud, seed=-1)


def test_optional_hand_frame_path_runs_end_to_end():
    import dataclasses

    cfg = tiny_generator_config()
    cfg = dataclasses.replace(cfg, denoiser=dataclasses.replace(cfg.denoiser, hand_frame_points=8))
    torch.manual_seed(0)
    res = sample_grasps(GraspDiffusionModel(cfg).eval(), box_cloud(), num_candidates=5, num_steps=3, sampler="ddim")
    assert res.trajectory.shape == (4, 5, 4, 4) and np.isfinite(res.trajectory).all()


def test_the_table_check_drops_hands_that_reach_through_the_table():
    from ovgrasp_studio.generation.model import GraspDiffusionModel, tiny_generator_config
    from ovgrasp_studio.gripper import lowest_z

    torch.manual_seed(0)
    model = GraspDiffusionModel(tiny_generator_config())
    rng = np.random.default_rng(0)
    cloud = (rng.normal(size=(400, 3)) * 0.03 + [0.0, 0.0, 0.06]).astype(np.float32)
    free = sample_grasps(model, cloud, num_candidates=64, num_steps=3, collision_filter=True)
    tabled = sample_grasps(model, cloud, num_candidates=64, num_steps=3, collision_filter=True, table_z=0.0)
    np.testing.assert_array_equal(free.poses, tabled.poses)          # the filter never changes the samples
    through = lowest_z(free.poses) < 0.0
    assert through.any() and (~through).any()
    np.testing.assert_array_equal(tabled.kept, free.kept & ~through)


def test_each_step_also_returns_the_denoisers_clean_guess(model):
    res = sample_grasps(model, box_cloud(), num_candidates=6, num_steps=4, seed=3)
    assert res.pred_original.shape == (4, 6, 4, 4)
    rot = res.pred_original[..., :3, :3]
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-4)
    # the last ancestral step lands on its own guess (no noise at s -> 0, sigma_R -> 0)
    np.testing.assert_allclose(res.pred_original[-1], res.poses, atol=1e-5)
    assert not np.allclose(res.pred_original[0], res.poses, atol=1e-3)   # the first guess is still rough
    kept = res.filtered()
    assert kept.pred_original.shape[1] == int(res.kept.sum())


def test_the_clean_guess_changes_nothing_that_is_sampled(model):
    """x̂₀ is computed beside the update and draws no random numbers: the poses are those of a
    loop that only updates the sample."""
    from ovgrasp_studio.generation.frames import NormalisedFrame
    from ovgrasp_studio.generation.clouds import resample_cloud

    res = sample_grasps(model, box_cloud(), num_candidates=5, num_steps=3, seed=7)
    cfg = model.config
    frame = NormalisedFrame.from_cloud(box_cloud(), cfg.scale_m, cfg.canonical_yaw)
    cloud_n = torch.from_numpy(frame.points_to_normalised(resample_cloud(box_cloud(), cfg.num_points,
                                                                         np.random.default_rng(7))))
    scheduler = make_scheduler("ddpm", model.schedule)
    scheduler.set_timesteps(3)
    generator = torch.Generator().manual_seed(7)
    with torch.inference_mode():
        ctx = model.encode(cloud_n[None])
        x = scheduler.init_sample(5, generator)
        for i in scheduler.timesteps:
            x = scheduler._step(model.denoise(x[None], scheduler.time(i), ctx)[0], i, x, generator)
    np.testing.assert_allclose(frame.poses_to_world(x).numpy(), res.poses, atol=1e-6)
