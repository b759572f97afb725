"""Masked crops: boxes, margins, background rules, resampling."""

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError
from ovgrasp_studio.grounding.scorer.crops import CropSpec, mask_boxes, masked_crops, square_boxes


def scene():
    """A 100 × 120 image: red rectangle rows 20–39, cols 30–69 on a blue half and a green half."""
    img = np.zeros((100, 120, 3), np.uint8)
    img[:, :60] = (0, 0, 200)
    img[:, 60:] = (0, 200, 0)
    img[20:40, 30:70] = (220, 10, 10)
    mask = np.zeros((100, 120), bool)
    mask[20:40, 30:70] = True
    return img, mask


def test_boxes_and_squares():
    _, mask = scene()
    box = mask_boxes(mask[None])[0]
    assert box.tolist() == [30, 20, 70, 40]                     # pixel edges, x1/y1 exclusive
    sq = square_boxes(box[None], margin=0.25, min_side=5)[0]
    assert sq.tolist() == [20.0, 0.0, 80.0, 60.0]                # side 40 × 1.5 = 60 around (50, 30)
    tiny = square_boxes(np.array([[10, 10, 11, 11]]), margin=0.1, min_side=12)[0]
    assert tiny[2] - tiny[0] == 12
    inside = square_boxes(np.array([[0, 0, 120, 100]]), margin=1.0, min_side=5, within_hw=(100, 120))[0]
    assert inside[2] - inside[0] == 120 and inside[0] == 0        # capped at the image and shifted into it
    with pytest.raises(InvalidInputError):
        mask_boxes(np.zeros((1, 5, 5), bool))


def test_grey_background_shows_only_the_region():
    img, mask = scene()
    crops, soft = masked_crops(img, mask[None], CropSpec(size=50, margin=0.25, background="grey"))
    assert crops.shape == (1, 50, 50, 3) and crops.dtype == np.uint8 and soft.shape == (1, 50, 50)
    # the crop spans x 20..80, y 0..60 at 1.2 view px per crop px: the rectangle is rows 17..33, cols 8..41
    c, s = crops[0], soft[0]
    assert s[25, 25] == pytest.approx(1.0) and s[2, 25] == 0.0 and s[25, 45] == 0.0
    np.testing.assert_array_equal(c[25, 25], (220, 10, 10))
    np.testing.assert_array_equal(c[2, 25], (128, 128, 128))      # outside the mask: flat grey, no blue/green
    assert ((c[s == 0] == 128).all())


def test_dim_and_keep_backgrounds_keep_context():
    img, mask = scene()
    dim, soft = masked_crops(img, mask[None], CropSpec(size=50, margin=0.25, background="dim", dim=0.5))
    keep, _ = masked_crops(img, mask[None], CropSpec(size=50, margin=0.25, background="keep"))
    out = soft[0] == 0
    left = out.copy()
    left[:, 25:] = False                                           # the blue half of the context
    np.testing.assert_array_equal(keep[0][left][0], (0, 0, 200))
    np.testing.assert_allclose(dim[0][left][0], (64, 64, 164), atol=1)   # halfway to grey


def test_off_image_parts_read_as_fill_and_area_average_when_shrinking():
    img = np.zeros((64, 64, 3), np.uint8)
    img[::2] = 255                                                 # 1-px stripes: an area average is mid-grey
    mask = np.ones((64, 64), bool)
    crops, soft = masked_crops(img, mask[None], CropSpec(size=16, margin=0.0, background="keep"))
    assert abs(float(crops[0].mean()) - 127.5) < 3
    corner = np.zeros((64, 64), bool)
    corner[:8, :8] = True
    crops, _ = masked_crops(img, corner[None], CropSpec(size=16, margin=1.0, background="keep", fill=(7, 8, 9)))
    np.testing.assert_array_equal(crops[0][0, 0], (7, 8, 9))       # the square pokes out of the image


def test_many_masks_and_bad_input():
    img, mask = scene()
    masks = np.stack([mask, np.roll(mask, 30, axis=0), ~mask])
    crops, soft = masked_crops(img, masks, CropSpec(size=24))
    assert crops.shape == (3, 24, 24, 3) and (soft.max(axis=(1, 2)) > 0.99).all()
    none, none_soft = masked_crops(img, np.zeros((0, 100, 120), bool), CropSpec(size=24))
    assert none.shape == (0, 24, 24, 3) and none_soft.shape == (0, 24, 24)
    with pytest.raises(InvalidInputError, match="size"):
        masked_crops(img, np.zeros((1, 10, 10), bool))
    with pytest.raises(InvalidInputError, match="background"):
        CropSpec(background="blur")
