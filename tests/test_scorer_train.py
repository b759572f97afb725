"""Training pieces of the offline scorer: labels, loss, calibration, and a few real steps."""

import numpy as np
import pytest

from ovgrasp_studio.grounding.scorer.data import (WHOLE, CropDatasetSpec, build_crop_dataset, imperfect_masks,
                                                  relevance)
from ovgrasp_studio.grounding.scorer.dual_encoder import DualEncoderConfig
from ovgrasp_studio.grounding.scorer.prompts import classes, inference_phrases, phrasings
from ovgrasp_studio.grounding.scorer.train import (TextBank, calibrate_tau_s, class_relevance, contrastive_loss, fit)


def test_relevance_is_pixel_iou():
    part_map = np.full((10, 10), -1)
    part_map[:5, :] = 0
    part_map[5:, :5] = 1
    exact0, exact1, whole = part_map == 0, part_map == 1, part_map >= 0
    half0 = exact0.copy()
    half0[:, 5:] = False
    rel = relevance(np.stack([exact0, exact1, whole, half0]), part_map, n_parts=2)
    np.testing.assert_allclose(rel[0], [1, 0, 0, 0, 50 / 75])
    np.testing.assert_allclose(rel[1, [1, WHOLE]], [1, 25 / 75])
    np.testing.assert_allclose(rel[2, WHOLE], 1)
    np.testing.assert_allclose(rel[3, 0], 0.5)
    rng = np.random.default_rng(0)
    variants = imperfect_masks([exact0, exact1], whole, rng)
    assert len(variants) >= 4 and all(v.shape == (10, 10) and v.dtype == bool for v in variants)


def test_phrasings_cover_every_class_and_keep_val_templates_apart():
    from ovgrasp_studio.objects.library import categories
    from ovgrasp_studio.objects.splits import seen_categories

    cls = classes()
    seen = seen_categories(categories())
    assert len(cls) == sum(len(categories()[c]) + 1 for c in seen) and ("mug", "handle") in cls and ("mug", None) in cls
    train, val = phrasings("mug", "handle"), phrasings("mug", "handle", "val")
    assert "the handle of a mug" in train and "a cup's grip" in train and not set(train) & set(val)
    assert inference_phrases("mug", "handle")[0] == "the handle of a mug"
    assert inference_phrases("tshape", None)[0] == "a T-shaped part"
    assert "an" in phrasings("scissors", "handles")[0] or "scissors" in phrasings("scissors", "handles")[0]


def test_contrastive_loss_prefers_aligned_embeddings():
    import torch

    torch.manual_seed(0)
    txt = torch.nn.functional.normalize(torch.randn(4, 16), dim=1)
    rel = torch.zeros(8, 4)
    rel[torch.arange(8), torch.arange(8) % 4] = 1.0
    rel[6, 2] = 0.6                                      # a half-right mask of class 2 in view 1
    groups = torch.tensor([0, 0, 0, 0, 1, 1, 1, 1])
    aligned = txt[torch.arange(8) % 4] + 0.05 * torch.randn(8, 16)
    aligned = torch.nn.functional.normalize(aligned, dim=1)
    scale = torch.tensor(np.log(20.0))
    good, parts = contrastive_loss(aligned, txt, scale, rel, groups)
    bad, _ = contrastive_loss(aligned[torch.randperm(8)], txt, scale, rel, groups)
    assert float(good) < float(bad) and set(parts) == {"i2t", "t2i", "view"}
    assert np.isfinite(float(good))


def test_null_option_penalises_a_confident_mask_where_the_part_is_absent():
    """A view without the part: the loss is lower when every mask scores under the null cosine."""
    import torch

    txt = torch.tensor([[1.0, 0.0], [0.0, 1.0]])                   # class 0 present, class 1 absent in the view
    rel = torch.tensor([[1.0, 0.0], [0.0, 0.0]])
    groups = torch.zeros(2, dtype=torch.long)
    applicable = torch.ones(2, 2, dtype=torch.bool)
    scale = torch.tensor(np.log(10.0))
    quiet = torch.nn.functional.normalize(torch.tensor([[1.0, 0.1], [0.3, -1.0]]), dim=1)   # mask 1 low for class 1
    loud = torch.nn.functional.normalize(torch.tensor([[1.0, 0.1], [0.3, 1.0]]), dim=1)     # mask 1 high for class 1
    lq, pq = contrastive_loss(quiet, txt, scale, rel, groups, applicable, null_score=0.5)
    ll, pl = contrastive_loss(loud, txt, scale, rel, groups, applicable, null_score=0.5)
    assert pq["view"] < pl["view"]
    _, p0 = contrastive_loss(loud, txt, scale, rel, groups)         # without the null option the absent class is ignored
    _, p1 = contrastive_loss(quiet, txt, scale, rel, groups)
    assert p0["view"] == pytest.approx(p1["view"], rel=0.2)


def test_calibrated_threshold_separates_right_from_wrong():
    scores = np.r_[np.linspace(0.6, 0.9, 20), np.linspace(0.1, 0.4, 20)]
    right = np.r_[np.ones(20, bool), np.zeros(20, bool)]
    tau = calibrate_tau_s(scores, right)
    assert 0.4 < tau < 0.6


@pytest.fixture(scope="module")
def tiny_crops(tmp_path_factory):
    spec = CropDatasetSpec(instances=("mug/000", "hammer/001"), seed=0)
    path = tmp_path_factory.mktemp("crops")
    ds = build_crop_dataset(spec, DualEncoderConfig(geometry=True), workers=1, progress=False, path=path)
    files = sorted(f.name for f in path.iterdir())
    assert [f.split("-")[0] + "-" + f.split("-")[1] for f in files] == ["hammer_001-0", "mug_000-0"]   # one per observation
    (path / files[0]).unlink()                                                 # a killed run: only that one re-renders
    again = build_crop_dataset(spec, DualEncoderConfig(geometry=True), workers=1, progress=False, path=path)
    assert np.array_equal(again.x, ds.x) and again.names == ds.names
    return ds


@pytest.mark.slow
def test_crop_set_labels(tiny_crops):
    ds = tiny_crops
    assert ds.x.shape[1:] == (14, 48, 48) and len(ds) == len(ds.rel) == len(ds.group)
    assert set(ds.names) == {"mug/000", "hammer/001"} and len(np.unique(ds.group)) >= 10
    rel = class_relevance(ds, np.arange(len(ds)))
    mug_handle, hammer_head = classes().index(("mug", "handle")), classes().index(("hammer", "head"))
    mug_rows = ds.category == ds.categories.index("mug")
    assert rel[mug_rows, mug_handle].max() == pytest.approx(1.0)          # an exact handle mask exists
    assert rel[mug_rows, hammer_head].max() == 0                           # no relevance across categories
    assert (ds.source == 0).any() and (ds.source == 1).any()


@pytest.mark.slow
def test_a_few_steps_reduce_the_loss(tiny_crops):
    from ovgrasp_studio.grounding.scorer.dual_encoder import build_model
    from ovgrasp_studio.grounding.scorer.text_encoder import shared_minilm

    bank = TextBank.build(shared_minilm(), "train", max_per_class=4)
    assert bank.embeddings.shape == (4 * len(classes()), 384)
    model = build_model(DualEncoderConfig(geometry=True))
    hist = fit(model, tiny_crops, bank, steps=30, batch_size=48, lr=3e-3, seed=0)
    loss = np.asarray(hist["loss"])
    assert np.isfinite(loss).all()
    assert loss[-5:].mean() < 0.8 * loss[:5].mean()


@pytest.mark.slow
def test_the_text_cache_reaches_disk_in_batches_and_at_exit(tmp_path, monkeypatch):
    """One new phrase per call must not rewrite the whole cache file each time (it was quadratic)."""
    from ovgrasp_studio.grounding.scorer import text_encoder

    monkeypatch.setenv("OVGRASP_CACHE", str(tmp_path))
    enc = text_encoder.MiniLMEncoder()
    writes = []
    original = enc._save_disk
    monkeypatch.setattr(enc, "_save_disk", lambda: (writes.append(1), original())[1])
    for i in range(text_encoder.SAVE_EVERY + 3):
        enc.embed([f"the {i}th handle of a test mug"])
    assert len(writes) == 1 and enc._unsaved == 3                # one batch written, three waiting
    enc._flush_if_unsaved()                                      # what atexit does
    assert len(writes) == 2 and enc.cache_path.is_file()
    again = text_encoder.MiniLMEncoder()
    assert np.allclose(again.embed(["the 0th handle of a test mug"]), enc.embed(["the 0th handle of a test mug"]))
