"""PointNet++ pieces against brute-force references, and the encoder's output shapes."""

import numpy as np
import pytest
import torch

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.generation.pointnet2 import (
    EncoderConfig,
    PointNet2Encoder,
    ball_query,
    farthest_point_sample,
    gather_points,
)


def reference_fps(points: np.ndarray, m: int) -> list[int]:
    chosen = [0]
    dist = np.full(len(points), np.inf)
    for _ in range(m - 1):
        dist = np.minimum(dist, ((points - points[chosen[-1]]) ** 2).sum(1))
        chosen.append(int(dist.argmax()))
    return chosen


def reference_ball_query(points, centre, radius, k):
    inside = [i for i in range(len(points)) if ((points[i] - centre) ** 2).sum() <= radius**2]
    return (inside + [inside[0]] * k)[:k]


def test_fps_matches_reference_and_spreads_points():
    rng = np.random.default_rng(0)
    pts = rng.random((2, 300, 3)).astype(np.float32)
    idx = farthest_point_sample(torch.from_numpy(pts), 40).numpy()
    for b in range(2):
        assert idx[b].tolist() == reference_fps(pts[b].astype(np.float64), 40)
        assert len(set(idx[b].tolist())) == 40
    # FPS centres cover the cloud better than the first 40 points do.
    def coverage(sel):
        return np.sqrt(((pts[0][:, None] - pts[0][sel][None]) ** 2).sum(-1)).min(1).max()
    assert coverage(idx[0]) < 0.7 * coverage(np.arange(40))


def test_fps_rejects_more_centres_than_points():
    with pytest.raises(InvalidInputError):
        farthest_point_sample(torch.zeros(1, 5, 3), 6)


def test_ball_query_matches_reference_order_and_padding():
    rng = np.random.default_rng(1)
    pts = rng.random((1, 200, 3)).astype(np.float32)
    centres = pts[:, [0, 17, 100]]
    idx = ball_query(torch.from_numpy(pts), torch.from_numpy(centres), 0.15, 8).numpy()
    for j in range(3):
        assert idx[0, j].tolist() == reference_ball_query(pts[0], centres[0, j], 0.15, 8)
    # An isolated centre gets only itself, repeated.
    lone = np.concatenate([pts, [[[5.0, 5.0, 5.0]]]], axis=1).astype(np.float32)
    got = ball_query(torch.from_numpy(lone), torch.tensor([[[5.0, 5.0, 5.0]]]), 0.1, 4)
    assert got.tolist() == [[[200, 200, 200, 200]]]


def test_gather_points_shapes():
    pts = torch.arange(24, dtype=torch.float32).view(1, 8, 3)
    out = gather_points(pts, torch.tensor([[[1, 2], [3, 3]]]))
    assert out.shape == (1, 2, 2, 3) and torch.equal(out[0, 1, 0], pts[0, 3])


def test_encoder_outputs_context_and_local_tokens():
    cfg = EncoderConfig(sa1_centres=64, sa1_samples=8, sa1_mlp=(16, 32), sa2_centres=16, sa2_samples=8,
                        sa2_mlp=(32, 48), global_mlp=(48, 80))
    enc = PointNet2Encoder(cfg, frame_scale_m=0.1)
    assert enc.sa1.radius == pytest.approx(0.2) and enc.sa2.radius == pytest.approx(0.5)  # metres / scale
    cloud = torch.randn(3, 256, 3)
    out = enc(cloud)
    assert out.context.shape == (3, 80)
    assert out.token_xyz.shape == (3, 16, 3) and out.token_features.shape == (3, 16, 48)
    # Token centres are cloud points (FPS picks, not new points).
    d = (out.token_xyz[:, :, None] - cloud[:, None]).square().sum(-1).min(-1).values
    assert float(d.max()) == 0.0
    # Different clouds give different contexts.
    assert not torch.allclose(out.context[0], out.context[1])
    with pytest.raises(InvalidInputError):
        enc(torch.randn(256, 3))


def test_hand_frame_path_sees_only_relative_geometry():
    """HandFrameGeometry's output is unchanged when cloud and poses turn and move together."""
    from ovgrasp_studio.generation.denoiser import HandFrameGeometry
    from ovgrasp_studio.lie.so3_torch import random_rotations

    torch.manual_seed(0)
    path = HandFrameGeometry(num_points=8, width=16, bands=2, out=12)
    g = torch.Generator().manual_seed(0)
    points = torch.randn(2, 40, 3, generator=g)
    rot = random_rotations(10, g).view(2, 5, 3, 3)
    t = torch.randn(2, 5, 3, generator=g)
    out = path(rot, t, points)
    assert out.shape == (2, 5, 12)
    turn = random_rotations(1, g)[0]
    shift = torch.tensor([0.3, -1.0, 2.0])
    moved = path(turn @ rot, t @ turn.T + shift, points @ turn.T + shift)
    assert torch.allclose(out, moved, atol=1e-4)
    # and it does depend on the pose relative to the cloud
    assert not torch.allclose(out, path(rot, t + 0.5, points), atol=1e-3)
