"""The SAM plumbing that needs no weights: tiling maps, logit resampling, prompt seeds, filters."""

import numpy as np
import pytest
import segment_anything  # noqa: F401  at collection, before any test opens MuJoCo's EGL context (see sam/masks.py)

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.sam.masks import ViewMasks, filter_logits, nms
from ovgrasp_studio.grounding.sam.seeds import segment_cloud, view_prompts
from ovgrasp_studio.grounding.sam.tiling import TileLayout
from ovgrasp_studio.grounding.sam.transforms import (
    FULL_WINDOW, check_prompts, check_window, encoder_input, image_region, sample_logits, scale_points, token_window,
    window_frame,
)


def test_grid_layout_for_six_views_of_256():
    layout = TileLayout.grid(6, (256, 256))
    assert {t[2] - t[0] for t in layout.tiles} == {341} and {t[3] - t[1] for t in layout.tiles} == {341}
    assert [t[:2] for t in layout.tiles] == [(0, 0), (341, 0), (682, 0), (0, 341), (341, 341), (682, 341)]
    assert TileLayout.grid(4, (256, 256)).tiles[0] == (0, 0, 512, 512)
    assert TileLayout.grid(16, (256, 256)).tiles[5] == (256, 256, 512, 512)
    # six tall crops (a bottle) pack as one row at a larger scale than six squares
    tall = TileLayout.grid(6, (256, 256), crops=[(100, 10, 160, 250)] * 6)
    assert tall.scale_xy(0)[0] > 1024 / 3 / 256 and all(t[2] <= 1024 and t[3] <= 1024 for t in tall.tiles)


def test_cropped_tiles_map_back():
    from ovgrasp_studio.grounding.sam.tiling import cloud_crop

    index = np.full((256, 256), -1, np.int32)
    index[40:200, 100:140] = 7
    crop = cloud_crop(index, margin=8)
    assert crop == (92, 32, 148, 208)
    layout = TileLayout.grid(2, (256, 256), crops=[crop, (0, 0, 256, 256)])
    img = np.full((256, 256, 3), 255, np.uint8)
    img[index >= 0] = (10, 20, 30)
    canvas = layout.compose([img, img])
    x, y = np.rint(layout.view_to_canvas(0, np.array([[120, 100]]))[0]).astype(int)
    assert tuple(canvas[y, x]) == (10, 20, 30)
    pts = np.array([[95.0, 40.0], [147.0, 200.0]])
    assert np.allclose(layout.canvas_to_view(0, layout.view_to_canvas(0, pts)), pts, atol=1e-3)
    low = np.where(np.all(canvas == (10, 20, 30), axis=2).reshape(256, 4, 256, 4).mean(axis=(1, 3)) > 0.5, 5.0, -5.0)
    back = (sample_logits(low, layout.region(0), (256, 256)) > 0) & layout.shown(0)
    truth = index >= 0
    assert (back & truth).sum() / (back | truth).sum() > 0.9


def test_tiling_maps_coordinates_and_pixels_back():
    rng = np.random.default_rng(0)
    layout = TileLayout.grid(6, (256, 256))
    assert layout.n_tiles == 6
    views, boxes = [], []
    for k in range(6):
        img = np.full((256, 256, 3), 255, np.uint8)
        y0, x0 = rng.integers(20, 150, 2)
        img[y0:y0 + 60, x0:x0 + 80] = (40 * k, 200, 255 - 40 * k)
        views.append(img)
        boxes.append((y0, x0))
    canvas = layout.compose(views)
    assert canvas.shape == (1024, 1024, 3)
    for k, (y0, x0) in enumerate(boxes):
        centre = np.array([[x0 + 40, y0 + 30]], np.float32)
        cx, cy = np.rint(layout.view_to_canvas(k, centre)[0]).astype(int)
        assert tuple(canvas[cy, cx]) == (40 * k, 200, 255 - 40 * k)
        pts = rng.uniform(0, 255, (20, 2))
        assert np.allclose(layout.canvas_to_view(k, layout.view_to_canvas(k, pts)), pts, atol=1e-3)
        # a canvas mask of this view's rectangle, at SAM's low resolution, resamples back onto the view
        canvas_mask = np.all(canvas == canvas[cy, cx], axis=2)
        low = np.where(canvas_mask.reshape(256, 4, 256, 4).mean(axis=(1, 3)) > 0.5, 5.0, -5.0)
        back = sample_logits(low, layout.region(k), (256, 256)) > 0
        truth = np.all(views[k] == views[k][y0 + 30, x0 + 40], axis=2)
        assert (back & truth).sum() / (back | truth).sum() > 0.9


def test_sample_logits_whole_image_and_shapes():
    low = np.full((2, 3, 256, 256), -1.0, np.float32)
    low[..., 64:128, 32:96] = 1.0                        # in the 1024 frame: x 128..384, y 256..512
    out = sample_logits(low, image_region((512, 1024)), (512, 1024))   # a 512 x 1024 image fills x, half of y
    assert out.shape == (2, 3, 512, 1024)
    mask = out[0, 0] > 0
    ys, xs = np.nonzero(mask)
    assert abs(xs.min() - 128) <= 2 and abs(xs.max() - 383) <= 2 and abs(ys.min() - 256) <= 2


def test_token_windows_cover_their_box():
    assert token_window((0, 0, 1024, 1024)) == FULL_WINDOW
    assert token_window((341, 0, 682, 341)) == (21, 0, 43, 22)           # the second of six 341² tiles
    assert token_window((341, 0, 682, 341), margin=6) == (15, 0, 49, 28)  # clipped at the top edge
    assert token_window((1020, 1020, 1024, 1024)) == (63, 63, 64, 64)    # never empty
    assert window_frame((21, 0, 43, 22)) == (336.0, 0.0, 688.0, 352.0)
    for bad in [(0, 0, 0, 5), (-1, 0, 5, 5), (0, 0, 65, 64), (10, 10, 5, 20)]:
        with pytest.raises(InvalidInputError, match="decoder window"):
            check_window(bad)


def test_logits_of_a_window_resample_like_the_whole_frame():
    """Logits decoded on a window, resampled through its frame, land on the same pixels as the
    same logits inside a whole-frame map (the bilinear samples are the same, away from the edge)."""
    rng = np.random.default_rng(0)
    full = rng.standard_normal((1, 2, 256, 256)).astype(np.float32)
    window = (21, 0, 43, 22)
    x0, y0, x1, y1 = window
    part = full[..., 4 * y0:4 * y1, 4 * x0:4 * x1]
    region = (341.0, 0.0, 682.0, 341.0)
    a = sample_logits(full, region, (120, 120))
    b = sample_logits(part, region, (120, 120), window_frame(window))
    assert b.shape == (1, 2, 120, 120) and np.allclose(a, b, atol=1e-4)


def test_encoder_input_and_point_scaling():
    img = np.zeros((300, 600, 3), np.uint8)
    img[:] = (123, 116, 103)
    x = encoder_input(img)
    assert x.shape == (1, 3, 1024, 1024)
    assert abs(x[0, :, :512, :].mean()) < 0.02 and (x[0, :, 512:, :] == 0).all()      # padded bottom
    assert np.allclose(scale_points([[600, 300]], (300, 600)), [[1024, 512]], atol=1)


@pytest.mark.parametrize("points,labels,msg", [
    (np.zeros((1, 3)), [1], "prompts must be"),
    ([[5, 500]], [1], "outside"),
    ([[5, 5]], [2], "labels"),
    ([[np.nan, 5]], [1], "NaN"),
])
def test_bad_prompts(points, labels, msg):
    with pytest.raises(InvalidInputError, match=msg):
        check_prompts(points, labels, (100, 100))


def test_bad_images():
    with pytest.raises(InvalidInputError, match="uint8"):
        encoder_input(np.zeros((10, 10, 3), np.float32))
    with pytest.raises(InvalidInputError, match="RGB"):
        encoder_input(np.zeros((10, 10), np.uint8))


def test_segment_cloud_separates_a_handle_and_is_deterministic():
    import trimesh
    body, _ = trimesh.sample.sample_surface(trimesh.creation.cylinder(radius=0.04, height=0.1), 2000, seed=0)
    handle, _ = trimesh.sample.sample_surface(trimesh.creation.icosphere(radius=0.01), 500, seed=1)
    pts = np.vstack([body, handle + [0.09, 0, 0]])
    labels = segment_cloud(pts, n_segments=8)
    assert np.array_equal(labels, segment_cloud(pts, n_segments=8))
    assert labels.shape == (2500,) and labels.max() < 8
    handle_labels = set(labels[2000:])
    assert not handle_labels & set(labels[:2000])          # no patch mixes the far handle with the body


def test_view_prompts_lie_inside_their_patch():
    index = np.full((50, 60), -1, np.int32)
    index[5:25, 5:55] = 0            # patch 0: a bar
    index[30:45, 10:40] = 1          # patch 1
    index[47:49, 0:3] = 2            # patch 2: too small
    labels = np.array([0, 1, 2], np.int32)
    xy, seg = view_prompts(index, labels, min_pixels=10)
    assert sorted(seg.tolist()) == [0, 1]
    for (x, y), s in zip(xy.astype(int), seg):
        assert index[y, x] == s
    bar = xy[seg == 0][0]
    assert 10 <= bar[1] <= 20                               # mid-height of the bar: farthest from its border


def test_filters_keep_good_masks_and_nms_removes_duplicates():
    logits = np.full((4, 40, 40), -10.0, np.float32)
    logits[0, 5:20, 5:20] = 10        # good
    logits[1, 5:20, 5:21] = 10        # near duplicate of 0, lower IoU
    logits[2, 25:35, 25:35] = 0.5     # unstable: logits close to the threshold
    logits[3, 25:35, 0:4] = 10        # off the cloud
    iou = np.array([0.95, 0.93, 0.99, 0.99], np.float32)
    on_cloud = np.zeros((40, 40), bool)
    on_cloud[:, 5:] = True
    kept = filter_logits(logits, iou, np.zeros((4, 2)), on_cloud=on_cloud)
    assert len(kept) == 2 and np.allclose(kept.predicted_iou, [0.95, 0.93])
    deduped = nms(kept)
    assert len(deduped) == 1 and deduped.predicted_iou[0] == np.float32(0.95)
    again = ViewMasks.from_arrays(deduped.to_arrays())
    assert np.array_equal(again.masks, deduped.masks)


def test_numpy_ports_agree_with_segment_anything_and_torchvision():
    import torch
    from segment_anything.utils.amg import batched_mask_to_box, build_point_grid, calculate_stability_score
    from torchvision.ops import nms as tv_nms

    from ovgrasp_studio.grounding.sam.automatic import grid_points
    from ovgrasp_studio.grounding.sam.masks import box_nms, masks_to_boxes, stability_score

    rng = np.random.default_rng(0)
    logits = rng.normal(0, 3, (12, 30, 40)).astype(np.float32)
    logits[:, :, :10] -= 20
    logits[3] = -5                                                   # an empty mask
    assert np.allclose(stability_score(logits[:3]), calculate_stability_score(torch.from_numpy(logits[:3]), 0.0, 1.0).numpy())
    masks = logits > 0
    assert np.array_equal(masks_to_boxes(masks), batched_mask_to_box(torch.from_numpy(masks)).numpy())
    corner = rng.uniform(0, 30, (40, 2))
    boxes = np.hstack([corner, corner + rng.uniform(2, 12, (40, 2))]).astype(np.float32)
    scores = rng.random(40).astype(np.float32)
    ref = tv_nms(torch.from_numpy(boxes), torch.from_numpy(scores), 0.3).numpy()
    assert np.array_equal(box_nms(boxes, scores, 0.3), ref)
    assert np.allclose(grid_points(5, (30, 40)), build_point_grid(5) * [40, 30] - 0.5)


def test_best_views_pick_the_views_showing_most_of_each_patch():
    from ovgrasp_studio.grounding.sam.seeds import best_views

    labels = np.array([0, 0, 1, 1], np.int32)
    a = np.array([[0, 0, 1, -1]])            # patch 0: 2 px, patch 1: 1 px
    b = np.array([[2, 3, 3, -1]])            # patch 0: 0 px, patch 1: 3 px
    c = np.array([[0, 2, -1, -1]])           # patch 0: 1 px, patch 1: 1 px
    chosen = best_views([a, b, c], labels, per_segment=1)
    assert chosen.tolist() == [[True, False], [False, True], [False, False]]
    two = best_views([a, b, c], labels, per_segment=2)
    assert two[:, 0].tolist() == [True, False, True]          # a patch not seen in a view is never chosen there
    xy, seg = view_prompts(np.array([[0, 0, 2, 2]] * 4), labels, min_pixels=1, allowed=np.array([False, True]))
    assert seg.tolist() == [1]
