"""The scorer's shape channels: normals and relative depth from a view's z-buffer."""

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.camera import ViewCamera
from ovgrasp_studio.grounding.scorer.dual_encoder import DualEncoderConfig, build_model, in_channels, tower_input
from ovgrasp_studio.grounding.scorer.geometry import DEPTH_RANGE_M, camera_normals, geometry_image
from ovgrasp_studio.grounding.views import View, render_views


def _view_of(depth: np.ndarray) -> View:
    h, w = depth.shape
    cam = ViewCamera(K=np.array([[100.0, 0, (w - 1) / 2], [0, 100.0, (h - 1) / 2], [0, 0, 1]]),
                     world_to_camera=np.eye(4), width=w, height=h)
    rgb = np.where(np.isfinite(depth)[..., None], 200, 255).astype(np.uint8).repeat(3, axis=2)
    index = np.where(np.isfinite(depth), 0, -1).astype(np.int32)
    return View(rgb=rgb, depth=depth.astype(np.float32), index=index, camera=cam, azimuth=0.0, elevation=0.0,
                point_spacing=0.002)


def test_a_plane_facing_the_camera_has_normals_along_minus_z_and_a_tilted_one_leans():
    flat = np.full((40, 40), 0.5)
    n, ok = camera_normals(flat, _view_of(flat).camera.K)
    assert ok[5:-5, 5:-5].all()
    np.testing.assert_allclose(n[ok], np.broadcast_to([0.0, 0.0, -1.0], n[ok].shape), atol=1e-6)
    u = np.arange(40)[None, :].repeat(40, axis=0)
    tilted = 0.5 + 0.002 * (u - 20)                             # farther to the right: the normal leans sideways
    n, ok = camera_normals(tilted, _view_of(tilted).camera.K)
    centre = n[15:25, 15:25].reshape(-1, 3)
    assert (centre[:, 2] < 0).all() and np.all(np.sign(centre[:, 0]) == np.sign(centre[0, 0])) and abs(centre[0, 0]) > 0.1


def test_geometry_image_is_neutral_where_nothing_is_seen_and_keeps_metric_depth():
    depth = np.full((32, 32), np.inf)
    depth[8:24, 8:24] = 0.5
    depth[8:24, 16:24] = 0.5 + DEPTH_RANGE_M / 2                 # a step back by half the range
    g = geometry_image(_view_of(depth))
    assert g.dtype == np.uint8 and g.shape == (32, 32, 3)
    assert (g[:4, :4] == 128).all()                              # background: no surface
    assert g[12, 10, 2] < g[12, 20, 2]                           # farther is brighter
    assert abs(int(g[12, 20, 2]) - int(g[12, 10, 2]) - 64) <= 2   # half the range = a quarter of 0..255
    assert (geometry_image(_view_of(np.full((8, 8), np.inf))) == 128).all()


def test_the_tower_reads_14_channels_from_a_view_and_refuses_a_bare_image():
    import torch

    rng = np.random.default_rng(0)
    pts = rng.normal(size=(800, 3)) * [0.03, 0.03, 0.05]
    view = render_views(pts, np.full((800, 3), 180, np.uint8), 1, 96)[0]
    masks = (view.index >= 0)[None]
    cfg = DualEncoderConfig(geometry=True)
    assert in_channels(cfg) == 14 and in_channels(DualEncoderConfig()) == 8
    x = tower_input(view.rgb, masks, cfg, geometry_image(view))
    assert x.shape == (1, 14, 48, 48)
    assert x[:, 8:].std() > 0                                     # the normals vary over a blob
    with pytest.raises(InvalidInputError, match="View itself"):
        tower_input(view.rgb, masks, cfg)
    with torch.inference_mode():
        out = build_model(cfg).eval().image(torch.from_numpy(x))
    assert out.shape == (1, cfg.embed_dim)


def test_a_mirrored_training_crop_mirrors_its_normals():
    from ovgrasp_studio.grounding.scorer.train import augment_inputs

    x = np.full((64, 14, 4, 4), 128, np.uint8)
    x[:, 8, :, :2] = 200                         # normal x leaning right on the left half (local crop)
    x[:, 11] = 60                                # context crop's normal x
    x[:, 9] = 90                                 # normal y: unchanged by a horizontal flip
    out = augment_inputs(x, np.random.default_rng(0)).numpy()
    flipped = out[:, 8, 0, 3] == 255 - 200       # the mirrored ones: right half now holds the negated lean
    assert flipped.any() and (~flipped).any()
    assert (out[flipped, 11] == 255 - 60).all() and (out[~flipped, 11] == 60).all()
    assert (out[:, 9] == 90).all() and (out[~flipped, 8, 0, :2] == 200).all()
