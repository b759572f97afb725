"""Part-coloured render: the picture shows each part in its colour, upright, with a legend."""

import numpy as np
from PIL import Image

from ovgrasp_studio.objects.library import load_object
from ovgrasp_studio.objects.render import BACKGROUND, part_color, render_parts, save_parts_png


def pixels_of(image, color, tol=0.0):
    """Mask of pixels whose colour is a shade (0.35-1.0 brightness) of ``color``."""
    c = np.asarray(color, dtype=np.float32)
    img = image.astype(np.float32)
    scale = (img @ c) / (c @ c)
    return (np.abs(img - scale[..., None] * c).max(axis=-1) <= 2.5 + tol) & (scale > 0.3)


def test_mug_parts_are_visible_and_upright():
    mug = load_object("mug/000")
    image = render_parts(mug, 320, 240, legend=False)
    assert image.shape == (240, 320, 3) and image.dtype == np.uint8
    rows = np.arange(240)[:, None].repeat(320, axis=1)
    cols = np.arange(320)[None, :].repeat(240, axis=0)
    masks = {p: pixels_of(image, part_color(mug.part_id(p))) for p in mug.part_names}
    for part, mask in masks.items():
        assert mask.sum() > 100, f"{part} is not visible"
    # The rim is above the body (z up = image up) and the handle (+x) appears to the right.
    assert rows[masks["rim"]].mean() < rows[masks["body"]].mean()
    assert cols[masks["handle"]].mean() > cols[masks["body"]].mean()
    background = (image == np.array(BACKGROUND, dtype=np.uint8)).all(axis=-1)
    assert 0.3 < background.mean() < 0.95


def test_legend_and_png(tmp_path):
    obj = load_object("hammer/001")
    with_legend = render_parts(obj, 320, 240)
    without = render_parts(obj, 320, 240, legend=False)
    assert (with_legend[:60, :100] != without[:60, :100]).any()
    path = save_parts_png(obj, tmp_path / "sub" / "hammer.png", 200, 150)
    loaded = np.asarray(Image.open(path))
    assert loaded.shape == (150, 200, 3)
