"""The fast encoder ops (blocked ball query, checkpointed per-cloud max-pooling) against the
original one-shot ones: the same network on the same inputs, so the same indices, the same
activations and, up to float summation order, the same gradients and loss curve."""

import numpy as np
import pytest
import torch

from ovgrasp_studio.generation import pointnet2
from ovgrasp_studio.generation.dataset import InMemoryGraspDataset
from ovgrasp_studio.generation.diffusion import diffusion_loss
from ovgrasp_studio.generation.model import GraspDiffusionModel, tiny_generator_config
from ovgrasp_studio.generation.train import TrainConfig, generator_steps, train_generator

from test_generation_train import samples


def surface_clouds(b=3, n=600, seed=0):
    """Box-surface clouds in normalised units, with exact duplicates (the reader's resampling
    repeats points), so pooling sees tied maxima."""
    rng = np.random.default_rng(seed)
    clouds = []
    for _ in range(b):
        extent = rng.uniform(0.3, 1.5, 3)
        p = rng.uniform(-1, 1, (n, 3)) * extent
        axis = rng.integers(0, 3, n)
        p[np.arange(n), axis] = np.sign(p[np.arange(n), axis]) * extent[axis]
        p[n // 2 : n // 2 + n // 10] = p[: n // 10]
        clouds.append(p)
    return torch.tensor(np.stack(clouds), dtype=torch.float32)


def test_blocked_ball_query_is_bit_identical_to_the_one_shot_one(monkeypatch):
    xyz = surface_clouds()
    centres = pointnet2.gather_points(xyz, pointnet2.farthest_point_sample(xyz, 50))
    centres[:, -1] = 9.0                                   # a centre with no neighbour at all
    monkeypatch.setattr(pointnet2, "_BLOCK_ELEMENTS", 7 * xyz.shape[1])   # 7 centres a block, uneven split
    for radius, k in ((0.2, 16), (0.5, 32), (0.05, 4)):
        dense = pointnet2.ball_query_dense(xyz, centres, radius, k)
        blocked = pointnet2.ball_query(xyz, centres, radius, k)
        assert torch.equal(blocked, dense)
    assert (dense[:, -1] == 0).all()


def test_farthest_point_sampling_runs_on_one_thread_and_restores_the_count():
    xyz = surface_clouds()
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        want = pointnet2.farthest_point_loop(xyz, 64)
        assert torch.equal(pointnet2.farthest_point_sample(xyz, 64), want)
        assert torch.get_num_threads() == 2
        with pytest.raises(RuntimeError), pointnet2.one_thread():
            assert torch.get_num_threads() == 1
            raise RuntimeError("inside")
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_grouped_max_pools_like_amax_and_sums_tied_gradients_alike():
    torch.manual_seed(0)
    mlp = pointnet2.shared_mlp([3, 8, 16])
    grouped = torch.randn(4, 5, 6, 3)
    grouped[:, :, 3:] = grouped[:, :, :3]                  # every neighbour twice: tied maxima everywhere
    grouped.requires_grad_(True)
    weights = torch.randn(4, 5, 16)

    def grads(pool):
        grouped.grad = None
        mlp.zero_grad()
        out = pool(grouped)
        (out * weights).sum().backward()
        return out.detach(), grouped.grad.clone(), [p.grad.clone() for p in mlp.parameters()]

    ref_out, ref_in, ref_params = grads(lambda g: mlp(g).amax(dim=2))
    out, d_in, params = grads(lambda g: pointnet2.grouped_max(mlp, g))
    assert torch.equal(out, ref_out)
    # amax splits a tie's gradient between the copies, max sends it to one: their sum agrees
    torch.testing.assert_close(d_in[:, :, :3] + d_in[:, :, 3:], ref_in[:, :, :3] + ref_in[:, :, 3:])
    for got, want in zip(params, ref_params):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)


def _random_head(model):
    # The shipped init zeroes the head, which zeroes every encoder gradient; compare real ones.
    torch.nn.init.normal_(model.denoiser.head.weight, std=0.1)
    for block in model.denoiser.blocks:
        torch.nn.init.normal_(block.film.weight, std=0.1)
    return model


def test_fast_ops_give_the_reference_loss_and_gradients(monkeypatch):
    monkeypatch.setattr(pointnet2, "_BLOCK_ELEMENTS", 16 * 256)   # force the blocked query on small clouds
    torch.manual_seed(0)
    model = _random_head(GraspDiffusionModel(tiny_generator_config(num_points=600))).train()
    clouds = surface_clouds()
    poses = torch.eye(4).repeat(3, 4, 1, 1)
    poses[..., :3, 3] = torch.randn(3, 4, 3) * 0.5
    results = {}
    for reference in (True, False):
        model.encoder.use_reference_ops(reference)
        encoding = model.encoder(clouds)
        model.zero_grad()
        loss, _ = diffusion_loss(model, clouds, poses, torch.Generator().manual_seed(3))
        loss.backward()
        results[reference] = (encoding, loss.detach(), {n: p.grad.clone() for n, p in model.named_parameters()})
    (enc_a, loss_a, grad_a), (enc_b, loss_b, grad_b) = results[True], results[False]
    assert torch.equal(enc_a.context, enc_b.context) and torch.equal(enc_a.token_features, enc_b.token_features)
    assert torch.equal(loss_a, loss_b)
    encoder_grads = [n for n in grad_a if n.startswith("encoder.")]
    assert all(grad_a[n].abs().sum() > 0 for n in encoder_grads)
    # float32 sums over thousands of (centre, neighbour) rows in another order: ~1e-6 apart
    worst = max(float((grad_b[n] - grad_a[n]).norm() / grad_a[n].norm().clamp_min(1e-12)) for n in grad_a)
    assert worst < 1e-4


def test_reference_flag_reaches_both_local_levels_and_is_not_saved():
    model = GraspDiffusionModel(tiny_generator_config())
    assert not model.encoder.sa1.reference and not model.encoder.sa2.reference
    model.encoder.use_reference_ops()
    assert model.encoder.sa1.reference and model.encoder.sa2.reference
    assert not any("reference" in key for key in model.state_dict())


def test_lockstep_steps_reproduce_train_generator():
    data = InMemoryGraspDataset(samples())
    cfg = TrainConfig(batch_size=2, grasps_per_cloud=2)
    full = train_generator(data, tiny_generator_config(), cfg, steps=3, progress=False)
    stepped = list(generator_steps(data, tiny_generator_config(), cfg, steps=3))
    assert len(stepped) == 3
    assert np.array_equal(np.asarray(stepped[-1]["loss"], np.float32), full.history["loss"])


@pytest.mark.parametrize("reference", [True, False])
def test_sampling_encodes_without_autograd_either_way(reference):
    model = GraspDiffusionModel(tiny_generator_config(num_points=600)).eval()
    model.encoder.use_reference_ops(reference)
    with torch.inference_mode():
        encoding = model.encoder(surface_clouds())
    assert encoding.context.shape == (3, model.config.encoder.context_dim)
