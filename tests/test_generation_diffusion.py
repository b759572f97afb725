"""Forward process, noise targets and the Eq. (1) loss."""

import numpy as np
import pytest
import torch
from scipy import stats

from ovgrasp_studio.generation.dataset import GraspSample, InMemoryGraspDataset
from ovgrasp_studio.generation.diffusion import add_noise, diffusion_loss, eps_from_score, score_from_eps
from ovgrasp_studio.generation.schedule import table_for
from ovgrasp_studio.generation.model import GraspDiffusionModel, tiny_generator_config
from ovgrasp_studio.generation.schedule import NoiseSchedule, ScheduleConfig
from ovgrasp_studio.generation.train import TrainConfig, generator_batch, train_generator
from ovgrasp_studio.gripper import pose_from_tcp
from ovgrasp_studio.lie import igso3
from ovgrasp_studio.lie.se3_torch import from_rt
from ovgrasp_studio.lie.so3_torch import exp, random_rotations, rotation_angle
from ovgrasp_studio.errors import InvalidInputError


def clean_poses(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    rot = random_rotations(1, g).expand(n, 3, 3)
    return from_rt(rot, torch.tensor([1.5, -1.0, 0.5]).expand(n, 3))


def test_schedule_is_monotone_with_the_documented_ends():
    sched = NoiseSchedule()
    s = torch.linspace(0, 1, 101)
    abar, sig = sched.alpha_bar(s), sched.sigma_r(s)
    assert torch.all(abar[1:] <= abar[:-1]) and torch.all(sig[1:] > sig[:-1])
    assert float(abar[0]) == pytest.approx(1.0) and float(abar[-1]) == pytest.approx(1e-4)
    assert float(sig[0]) == pytest.approx(0.02) and float(sig[-1]) == pytest.approx(2.0)
    with pytest.raises(InvalidInputError):
        ScheduleConfig(sigma_r_min=1.0, sigma_r_max=0.5)


def test_largest_noise_level_is_standard_normal_and_uniform_rotation():
    n = 3000
    poses0 = clean_poses(n)
    noised = add_noise(poses0, torch.ones(n), NoiseSchedule(), torch.Generator().manual_seed(1))
    t = noised.poses[:, :3, 3].numpy()
    assert np.abs(t.mean(0)).max() < 0.08 and np.abs(t.std(0) - 1).max() < 0.05
    for d in range(3):
        assert stats.kstest(t[:, d], "norm").statistic < 0.04
    # Uniform on SO(3): the angle follows the Haar law (w - sin w)/pi and E[R] = 0.
    angles = rotation_angle(noised.poses[:, :3, :3].double()).numpy()
    assert stats.kstest(angles, igso3.haar_angle_cdf).statistic < 0.05
    assert np.abs(noised.poses[:, :3, :3].mean(0).numpy()).max() < 0.06
    # The same test tells a mid-level IGSO(3) apart from uniform (it has power).
    mid = add_noise(poses0, torch.full((n,), 0.6), NoiseSchedule(), torch.Generator().manual_seed(1))
    mid_angles = rotation_angle(mid.poses[:, :3, :3].double()).numpy()
    assert stats.kstest(mid_angles, igso3.haar_angle_cdf).statistic > 0.2


def test_noised_rotations_stay_on_so3_and_targets_are_consistent():
    n = 2000
    poses0 = clean_poses(n, seed=3)
    sched = NoiseSchedule()
    s = torch.rand(n, generator=torch.Generator().manual_seed(2))
    noised = add_noise(poses0, s, sched, torch.Generator().manual_seed(4))
    rot = noised.poses[:, :3, :3]
    eye = torch.eye(3).expand(n, 3, 3)
    assert torch.allclose(rot.transpose(1, 2) @ rot, eye, atol=1e-5)
    assert torch.allclose(torch.det(rot), torch.ones(n), atol=1e-5)
    # R_s = R_0 exp(v) and t_s = sqrt(abar) t_0 + sqrt(1 - abar) eps_t.
    assert torch.allclose(poses0[:, :3, :3] @ exp(noised.rotvec), rot, atol=1e-5)
    abar = sched.alpha_bar(s)[:, None]
    expect = abar.sqrt() * poses0[:, :3, 3] + (1 - abar).sqrt() * noised.eps_t
    assert torch.allclose(noised.poses[:, :3, 3], expect, atol=1e-5)
    # Unit-variance targets at every level: E|eps_R|^2 = 3 = E|eps_t|^2.
    assert float(noised.eps_r.square().sum(-1).mean()) == pytest.approx(3.0, rel=0.08)
    assert float(noised.eps_t.square().sum(-1).mean()) == pytest.approx(3.0, rel=0.08)


def test_small_noise_eps_r_is_the_added_lie_algebra_noise():
    n = 2000
    poses0 = clean_poses(n)
    noised = add_noise(poses0, torch.zeros(n), NoiseSchedule(), torch.Generator().manual_seed(5))
    sigma = 0.02
    assert torch.allclose(noised.eps_r, noised.rotvec / sigma, atol=5e-3)
    assert float(noised.eps_r.std()) == pytest.approx(1.0, rel=0.05)


def test_eps_and_score_convert_both_ways():
    table = table_for(ScheduleConfig())
    sigma = torch.tensor([0.03, 0.4, 1.9])
    score = torch.randn(3, 3)
    assert torch.allclose(score_from_eps(table, eps_from_score(table, score, sigma), sigma), score, atol=1e-5)


def test_loss_is_eq1_sum_of_translation_and_rotation_terms():
    torch.manual_seed(0)
    model = GraspDiffusionModel(tiny_generator_config())
    cloud = torch.randn(2, 256, 3) * 0.3
    poses0 = clean_poses(6).view(2, 3, 4, 4)
    loss, parts = diffusion_loss(model, cloud, poses0, torch.Generator().manual_seed(0))
    assert float(loss.detach()) == pytest.approx(float(parts["loss_t"] + parts["loss_r"]), rel=1e-6)
    loss.backward()
    assert all(p.grad is not None for p in model.parameters() if p.requires_grad)


def _toy_sample():
    rng = np.random.default_rng(0)
    cloud = (rng.normal(size=(300, 3)) * 0.03 + [0.4, 0.0, 0.05]).astype(np.float32)
    grasp = pose_from_tcp(np.array([0.4, 0.0, 0.08]), np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
    return GraspSample(cloud, grasp, 1.0)


def _eval_loss(model, sample, draws=256):
    cfg = model.config
    clouds, poses = generator_batch([sample], cfg, np.random.default_rng(0), augment_yaw=False)
    with torch.no_grad():
        return float(diffusion_loss(model, clouds, poses.expand(-1, draws, -1, -1), torch.Generator().manual_seed(9))[0])


@pytest.mark.slow   # ~2 s on an idle 2-core machine, 10 s under load
def test_loss_decreases_when_overfitting_one_example():
    sample = _toy_sample()
    torch.manual_seed(0)
    model = GraspDiffusionModel(tiny_generator_config())
    before = _eval_loss(model, sample)
    result = train_generator(InMemoryGraspDataset([sample]), model=model, steps=100, progress=False,
                             train=TrainConfig(lr=3e-3, batch_size=1, grasps_per_cloud=32, augment_yaw=False))
    after = _eval_loss(result.model, sample)
    assert before == pytest.approx(6.0, rel=0.1)        # zero-initialised head: eps_hat = 0, E|eps|^2 = 3 + 3
    assert after < 0.7 * before, (before, after)
    assert result.history["loss"][-10:].mean() < result.history["loss"][:10].mean()


def test_output_weighting_rescales_only_the_rotation_term():
    torch.manual_seed(0)
    model = GraspDiffusionModel(tiny_generator_config())
    with torch.no_grad():
        model.denoiser.head.weight.normal_()          # non-zero predictions
    cloud = torch.randn(1, 256, 3) * 0.3
    poses0 = clean_poses(4).view(1, 4, 4, 4)
    s = torch.full((1, 4), 0.1)                      # sigma_R ~ 0.03: c_out ~ 34
    eps, parts = diffusion_loss(model, cloud, poses0, torch.Generator().manual_seed(0), s=s)
    out, parts_out = diffusion_loss(model, cloud, poses0, torch.Generator().manual_seed(0), s=s,
                                    rotation_weighting="output")
    assert torch.equal(parts["loss_r"], parts_out["loss_r"])       # parts are reported unweighted
    c_out = float(model.schedule.rotation_output_scale(torch.tensor(0.1)))
    expect = parts["loss_t"] + parts["loss_r"] / c_out**2
    assert float(out.detach()) == pytest.approx(float(expect), rel=1e-4)
    with pytest.raises(InvalidInputError):
        diffusion_loss(model, cloud, poses0, rotation_weighting="x0")
